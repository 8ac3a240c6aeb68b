//! Solve times on a synthetic 8-variable, 3-level problem sequence: 1000
//! consecutive cycles with slowly varying `A`, `b`, some bounds active, one
//! variable locked (lower == upper == 0), plus the regularising level.
//!
//! Prints a table of median / p99 per solve (one timed solve per cycle,
//! warm-started as a control loop would) and then runs criterion.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group};
use hqp::{BackendKind, Level, Problem, Solution, Solver};
use nalgebra::{DMatrix, DVector};
use uam_stats::Summary;

const CYCLES: usize = 1000;

/// Cycle `k` of the sequence (10 ms apart): level 1 six rows, level 2 one
/// row, level 3 one row; the level-1 target grows past what the box allows
/// for part of the run.
fn problem(k: usize, n: usize, levels: usize) -> Problem {
    let t = k as f64 * 0.01;
    let mut lo = DVector::from_element(n, -0.5);
    let mut hi = DVector::from_element(n, 0.5);
    lo[n / 2] = 0.0;
    hi[n / 2] = 0.0;
    lo[0] = -1.0;
    hi[0] = 1.0;
    let mut ls = Vec::with_capacity(levels);
    for l in 0..levels {
        let rows = if l == 0 { 6.min(n - 1) } else { 1 };
        let a = DMatrix::from_fn(rows, n, |i, j| {
            let phase = (l * 17 + i * 5 + j * 3) as f64;
            (0.7 * phase + 0.3 * t).sin() + if i == j { 1.0 } else { 0.0 }
        });
        let amp = if l == 0 {
            0.6 + 0.5 * (0.5 * t).sin()
        } else {
            0.4
        };
        let b = DVector::from_fn(rows, |i, _| amp * ((i + l) as f64 + t).cos());
        ls.push(Level::new(a, b));
    }
    Problem::new(n, lo, hi, ls).expect("valid synthetic problem")
}

fn sequence(n: usize, levels: usize) -> Vec<Problem> {
    (0..CYCLES).map(|k| problem(k, n, levels)).collect()
}

/// Times one solve per cycle over the sequence, `reps` times.
fn table_row(name: &str, backend: BackendKind, seq: &[Problem], reps: usize) {
    let mut solver = Solver::new(backend);
    let mut out = Solution::default();
    for p in seq.iter().take(20) {
        solver.solve_into(p, &mut out).expect("solve");
    }
    let mut times = Vec::with_capacity(seq.len() * reps);
    for _ in 0..reps {
        for p in seq {
            let t0 = Instant::now();
            solver.solve_into(black_box(p), &mut out).expect("solve");
            times.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    let s = Summary::of(&mut times);
    println!(
        "{name:<28} {:>9.2} {:>9.2} {:>9.2} {:>10}",
        s.p50,
        s.p99,
        s.max,
        solver.fallbacks()
    );
}

fn print_table() {
    println!("\nper-solve times over {CYCLES} cycles (µs)");
    println!(
        "{:<28} {:>9} {:>9} {:>9} {:>10}",
        "case", "median", "p99", "max", "fallbacks"
    );
    let seq = sequence(8, 3);
    table_row("n=8 L=3 native", BackendKind::Native, &seq, 5);
    table_row("n=8 L=3 clarabel HQP", BackendKind::Clarabel, &seq, 1);
    table_row("n=8 L=3 weighted QP", BackendKind::Weighted, &seq, 1);
    table_row("n=8 L=3 NSB", BackendKind::Nsb, &seq, 1);
    let shapes = [
        (11, 3),
        (16, 3),
        (8, 1),
        (8, 2),
        (8, 4),
        (8, 5),
        (8, 6),
        (16, 6),
    ];
    for (n, levels) in shapes {
        let seq = sequence(n, levels);
        table_row(
            &format!("n={n} L={levels} native"),
            BackendKind::Native,
            &seq,
            2,
        );
    }
    println!();
}

fn bench(c: &mut Criterion) {
    let seq = sequence(8, 3);
    let mut g = c.benchmark_group("hqp_n8_l3");
    for backend in [
        BackendKind::Native,
        BackendKind::Clarabel,
        BackendKind::Weighted,
        BackendKind::Nsb,
    ] {
        let mut solver = Solver::new(backend);
        let mut out = Solution::default();
        let mut k = 0;
        g.bench_function(backend.as_str(), |b| {
            b.iter(|| {
                solver
                    .solve_into(black_box(&seq[k % CYCLES]), &mut out)
                    .expect("solve");
                k += 1;
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    print_table();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
