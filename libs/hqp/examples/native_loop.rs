//! Profiling aid: solves the synthetic bench sequence with the native backend.
use hqp::{BackendKind, Level, Problem, Solution, Solver};
use nalgebra::{DMatrix, DVector};
const CYCLES: usize = 1000;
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

fn main() {
    let seq = sequence(8, 3);
    let mut s = Solver::new(BackendKind::Native);
    let mut out = Solution::default();
    for p in &seq {
        s.solve_into(p, &mut out).unwrap();
    }
    let mut acc = 0.0;
    for _ in 0..3 {
        for p in &seq {
            s.solve_into(p, &mut out).unwrap();
            acc += out.x[0];
        }
    }
    println!("{acc}");
}
