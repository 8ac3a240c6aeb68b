//! The full three-level solve on the paper's UAM along an approach (a
//! closed-loop run of the planner on a kinematic plant).
//!
//! 1. Every consecutive cycle of the approach, the grasp and the rise
//!    (1240 cycles, 10 ms apart), solved in order and warm-started as in
//!    the planner (one solver, the solution buffers reused): native and
//!    clarabel in the same run, median, p90, p99 and max per solve.
//! 2. 100 configurations spread over the approach, for every backend:
//!    native and clarabel strict priority, the weighted QP and NSB
//!    baselines.
//!
//! Then criterion over the 100-solve sweep and over the consecutive run.
//! `HQP_DUMP_CASES=FILE` also writes the consecutive cycles in the
//! `uam hqp bench` format; `HQP_CONSECUTIVE_ONLY=1` stops after table 1.

use std::hint::black_box;
use std::time::Instant;

use criterion::Criterion;
use hqp::{BackendKind, Problem, Solution, Solver};
use uam_config::{Airframe, Scenario};
use uam_msgs::Phase;
use uam_planner::{Mission, Planner, PlannerParams, tasks};
use uam_stats::{Summary, quantile};

#[path = "../tests/support/plant.rs"]
mod plant;

/// The problems of every cycle from the start of the approach, `dt`
/// apart: the approach alone with `through_grasp` false, else the approach,
/// the grasp and the rise after it (the arm moves in all three).
fn approach_cycles(dt: f64, through_grasp: bool) -> Vec<Problem> {
    let a = Airframe::paper();
    let s = Scenario::paper(Some(&a)).expect("scenario");
    let pp = PlannerParams::new(&a, &s.mission).expect("params");
    let mut planner = Planner::new(pp.clone());
    let mut mission = Mission::new(pp.phases.clone());
    let mut plant = plant::Plant::new(&a, &s);
    let mut all = Vec::new();
    for k in 0..(30.0 / dt) as u64 {
        let t_ns = (k as f64 * dt * 1e9) as u64;
        let st = plant.state(t_ns);
        let goal = mission.update(&st);
        let wanted = match goal.phase {
            Phase::Approach => true,
            Phase::Grasp | Phase::Disengage => through_grasp,
            _ => false,
        };
        if wanted {
            all.push(tasks::build(&pp, &st, &goal).expect("tasks"));
        }
        let out = planner.step(&st, t_ns);
        let (Some(b), Some(j)) = (out.body, out.joints) else {
            panic!("no references at {t_ns}");
        };
        let mut xi = b.velocity_w_mps.to_vec();
        xi.push(b.yaw_rate_radps);
        xi.extend_from_slice(&j.qdot_radps[..4]);
        plant.apply(&xi, dt);
        let last = if through_grasp {
            Phase::Hold
        } else {
            Phase::Grasp
        };
        if goal.phase == last {
            break;
        }
    }
    all.into_iter().map(|t| t.problem).collect()
}

/// The problems of 100 cycles, evenly spread over the approach.
fn approach_problems() -> Vec<Problem> {
    let all = approach_cycles(1.0 / 120.0, false);
    assert!(all.len() >= 100, "approach of {} cycles only", all.len());
    let step = all.len() as f64 / 100.0;
    (0..100)
        .map(|i| all[(i as f64 * step) as usize].clone())
        .collect()
}

const BACKENDS: [BackendKind; 4] = [
    BackendKind::Native,
    BackendKind::Clarabel,
    BackendKind::Weighted,
    BackendKind::Nsb,
];

fn table(problems: &[Problem]) {
    println!("per solve over 100 approach configurations × 20 sweeps (µs)");
    println!(
        "{:<10} {:>9} {:>9} {:>9} {:>10} {:>12} {:>13}",
        "backend", "median", "p99", "max", "fallbacks", "iters/solve", "µs/iteration"
    );
    for b in BACKENDS {
        let mut solver = Solver::new(b);
        let mut times = Vec::with_capacity(problems.len() * 20);
        let mut iterations = 0u64;
        for _ in 0..20 {
            for p in problems {
                let t = Instant::now();
                let sol = solver.solve(p).expect("solve");
                times.push(t.elapsed().as_secs_f64() * 1e6);
                // Interior-point (clarabel) or active-set (native) iterations.
                iterations += sol
                    .levels
                    .iter()
                    .map(|l| u64::from(l.iterations))
                    .sum::<u64>();
                black_box(sol);
            }
        }
        let total: f64 = times.iter().sum();
        let iters = iterations as f64 / times.len() as f64;
        let s = Summary::of(&mut times);
        println!(
            "{:<10} {:>9.1} {:>9.1} {:>9.1} {:>10} {:>12.1} {:>13.2}",
            b.as_str(),
            s.p50,
            s.p99,
            s.max,
            solver.fallbacks(),
            iters,
            if iterations > 0 {
                total / iterations as f64
            } else {
                f64::NAN
            }
        );
    }
}

/// Per-solve times of the consecutive cycles, `reps` passes after one
/// warm-up pass, with one solver and one reused solution.
fn consecutive(cycles: &[Problem], backend: BackendKind, reps: usize) -> (Vec<f64>, u64) {
    let mut solver = Solver::new(backend);
    let mut out = Solution::default();
    for p in cycles {
        solver.solve_into(p, &mut out).expect("solve");
    }
    let mut times = Vec::with_capacity(cycles.len() * reps);
    for _ in 0..reps {
        for p in cycles {
            let t = Instant::now();
            solver.solve_into(black_box(p), &mut out).expect("solve");
            times.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    times.sort_by(f64::total_cmp);
    (times, solver.fallbacks())
}

fn consecutive_table(cycles: &[Problem]) {
    println!(
        "per solve over {} consecutive cycles of the approach, grasp and rise, 10 ms apart, warm-started (µs)",
        cycles.len()
    );
    println!(
        "{:<10} {:>6} {:>9} {:>9} {:>9} {:>9} {:>10}",
        "backend", "passes", "median", "p90", "p99", "max", "fallbacks"
    );
    for (b, reps) in [(BackendKind::Native, 20), (BackendKind::Clarabel, 1)] {
        let (t, fallbacks) = consecutive(cycles, b, reps);
        println!(
            "{:<10} {:>6} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>10}",
            b.as_str(),
            reps,
            quantile(&t, 0.5),
            quantile(&t, 0.9),
            quantile(&t, 0.99),
            quantile(&t, 1.0),
            fallbacks
        );
    }
    println!();
}

fn main() {
    let cycles = approach_cycles(0.01, true);
    assert!(
        cycles.len() >= 1000,
        "approach and grasp of {} cycles only",
        cycles.len()
    );
    if let Some(path) = std::env::var_os("HQP_DUMP_CASES") {
        // The sequence in the `uam hqp bench` format, to time other solvers on it.
        let cases: Vec<hqp::ProblemSpec> = cycles.iter().map(hqp::ProblemSpec::from).collect();
        let json = serde_json::to_string(&serde_json::json!({ "cases": cases })).expect("json");
        std::fs::write(&path, json).expect("write the cases file");
        println!("wrote {} cases to {}", cycles.len(), path.to_string_lossy());
    }
    consecutive_table(&cycles);
    if std::env::var_os("HQP_CONSECUTIVE_ONLY").is_some() {
        return;
    }
    let problems = approach_problems();
    table(&problems);
    let mut c = Criterion::default().configure_from_args();
    let mut g = c.benchmark_group("hqp_100_approach_solves");
    for b in BACKENDS {
        let mut solver = Solver::new(b);
        g.bench_function(b.as_str(), |bench| {
            bench.iter(|| {
                for p in &problems {
                    black_box(solver.solve(black_box(p)).ok());
                }
            })
        });
    }
    g.finish();
    let mut g = c.benchmark_group("hqp_consecutive_approach");
    for b in [BackendKind::Native, BackendKind::Clarabel] {
        let mut solver = Solver::new(b);
        let mut out = Solution::default();
        let mut k = 0;
        g.bench_function(b.as_str(), |bench| {
            bench.iter(|| {
                solver
                    .solve_into(black_box(&cycles[k % cycles.len()]), &mut out)
                    .expect("solve");
                k += 1;
            })
        });
    }
    g.finish();
    c.final_summary();
}
