//! The full three-level solve on the paper's UAM at 100 configurations
//! along an approach (a closed-loop run of the planner on a kinematic
//! plant), for every backend: native and clarabel strict priority, the
//! weighted QP and NSB baselines. Prints median and p99 per solve, then
//! runs criterion over the 100-solve sweep.

use std::hint::black_box;
use std::time::Instant;

use criterion::Criterion;
use hqp::{BackendKind, Problem, Solver};
use uam_config::{Airframe, Scenario};
use uam_msgs::Phase;
use uam_planner::{Mission, Planner, PlannerParams, tasks};

#[path = "../tests/support/plant.rs"]
mod plant;

/// The problems of 100 cycles, evenly spread over the approach.
fn approach_problems() -> Vec<Problem> {
    let a = Airframe::paper();
    let s = Scenario::paper(Some(&a)).expect("scenario");
    let pp = PlannerParams::new(&a, &s).expect("params");
    let mut planner = Planner::new(pp.clone());
    let mut mission = Mission::new(pp.phases.clone());
    let mut plant = plant::Plant::new(&a, &s);
    let dt = 1.0 / 120.0;
    let mut all = Vec::new();
    for k in 0..(30.0 / dt) as u64 {
        let t_ns = (k as f64 * dt * 1e9) as u64;
        let st = plant.state(t_ns);
        let goal = mission.update(&st);
        if goal.phase == Phase::Approach {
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
        if goal.phase == Phase::Grasp {
            break;
        }
    }
    assert!(all.len() >= 100, "approach of {} cycles only", all.len());
    let step = all.len() as f64 / 100.0;
    (0..100)
        .map(|i| all[(i as f64 * step) as usize].problem.clone())
        .collect()
}

const BACKENDS: [BackendKind; 4] = [
    BackendKind::Native,
    BackendKind::Clarabel,
    BackendKind::Weighted,
    BackendKind::Nsb,
];

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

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
        times.sort_by(f64::total_cmp);
        println!(
            "{:<10} {:>9.1} {:>9.1} {:>9.1} {:>10} {:>12.1} {:>13.2}",
            b.as_str(),
            percentile(&times, 0.5),
            percentile(&times, 0.99),
            times[times.len() - 1],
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

fn main() {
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
    c.final_summary();
}
