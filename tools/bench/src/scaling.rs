//! How the planner's cost grows: HQP solve time against arm DOF and against
//! the number of levels, native and clarabel backends in the same run.
//!
//! - DOF: synthetic DH arms with 4, 7 and 12 joints (alternating 90° and 0°
//!   twists, total reach 0.5 m, the paper's mount), the paper's three tasks
//!   (EE tracking with its 6 rows, joint-limit avoidance, CoG alignment) and
//!   the body and joint-rate box, at consecutive cycles 10 ms apart along a
//!   smooth joint motion with a target moving away from the EE; 4 + n
//!   variables (8, 11, 16).
//! - Levels: dense synthetic problems with 8 variables and 1–6 levels of 2
//!   rows each (later levels conflict with earlier ones), a box, targets
//!   drifting from cycle to cycle.
//!
//! Each sweep solves its cycles in order with one solver (warm-started as
//! the planner does) and times each solve.

use anyhow::Result;
use hqp::{BackendKind, Level, Problem, Solver};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::FRAC_PI_2;
use std::time::Instant;
use uam_kinematics::{BodyPose, DhLink, EulerInverseSettings, LinkCog, UamModel, evaluate};

use uam_stats::quantile;

/// One row of the scaling table.
#[derive(Debug, Clone)]
pub struct ScalingRow {
    /// `dof` or `levels`.
    pub sweep: &'static str,
    /// Backend asked for.
    pub backend: &'static str,
    /// Variables.
    pub n: usize,
    /// User levels.
    pub levels: usize,
    /// Solves timed.
    pub solves: usize,
    /// Median per solve, µs.
    pub median_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Maximum, µs.
    pub max_us: f64,
    /// Cycles that fell back to clarabel.
    pub fallbacks: u64,
}

/// A synthetic arm with `n` joints.
pub fn synthetic_arm(n: usize) -> UamModel {
    let reach = 0.5;
    let links = (0..n)
        .map(|i| DhLink {
            theta_offset_rad: 0.0,
            d_m: if i == 0 { 0.077 } else { 0.0 },
            a_m: if i == 0 {
                0.0
            } else {
                reach / (n - 1).max(1) as f64
            },
            alpha_rad: if i % 2 == 0 { FRAC_PI_2 } else { 0.0 },
        })
        .collect();
    UamModel {
        links,
        link_mass_kg: vec![0.5 / n as f64; n],
        link_cog: LinkCog::Midpoint,
        ..UamModel::paper()
    }
}

/// The three-task HQP of `model` at cycle `k` (10 ms per cycle).
pub fn arm_problem(model: &UamModel, k: usize) -> Result<Problem> {
    let n = model.n_joints();
    let t = k as f64 * 0.01;
    let q: Vec<f64> = (0..n)
        .map(|i| 0.4 * (0.5 * t + i as f64).sin() + if i == 1 { 0.3 } else { 0.0 })
        .collect();
    let (q_min, q_max) = (vec![-1.2; n], vec![1.2; n]);
    let body = BodyPose::level([0.1 * t, 0.0, 1.0], 0.05 * t);
    let s = evaluate(
        model,
        &body,
        &q,
        &q_min,
        &q_max,
        &EulerInverseSettings::default(),
    )?;
    let k1 = [1.1, 1.1, 1.1, 0.0, 0.5, 2.0];
    let target = [0.3 + 0.05 * t, 0.1, -0.1, 0.0, 0.0, 0.0];
    let b1: Vec<f64> = (0..6)
        .map(|i| k1[i] * (s.ee.ee_pose[i] + target[i] - s.ee.ee_pose[i]))
        .collect();
    let nv = 4 + n;
    let row = |v: &DVector<f64>| DMatrix::from_fn(1, nv, |_, j| v[j]);
    let levels = vec![
        Level::new(s.ee.j_c.clone(), DVector::from_vec(b1)),
        Level::new(row(&s.j_l), DVector::from_element(1, -2.0 * s.sigma_l)),
        Level::new(
            row(&s.cog.j_g),
            DVector::from_element(1, -2.0 * s.cog.sigma_g),
        ),
    ];
    let mut lo = vec![-0.5, -0.5, -0.5, -0.5];
    let mut hi = vec![0.5, 0.5, 0.5, 0.5];
    lo.extend(std::iter::repeat_n(-0.3, n));
    hi.extend(std::iter::repeat_n(0.3, n));
    Ok(Problem::new(
        nv,
        DVector::from_vec(lo),
        DVector::from_vec(hi),
        levels,
    )?)
}

/// A dense problem with `n` variables and `levels` levels of 2 rows at cycle `k`.
pub fn dense_problem(n: usize, levels: usize, k: usize) -> Result<Problem> {
    // A fixed linear congruential sequence: the same matrices every run.
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15 ^ (n as u64 * 31 + levels as u64);
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let t = k as f64 * 0.01;
    let ls = (0..levels)
        .map(|l| {
            let a = DMatrix::from_fn(2, n, |_, _| next());
            let b = DVector::from_fn(2, |r, _| 0.8 * (t + l as f64 + r as f64).sin());
            Level::new(a, b)
        })
        .collect();
    Ok(Problem::new(
        n,
        DVector::from_element(n, -1.0),
        DVector::from_element(n, 1.0),
        ls,
    )?)
}

fn time(sweep: &'static str, backend: BackendKind, cases: &[Problem]) -> Result<ScalingRow> {
    let mut solver = Solver::new(backend);
    let mut times = Vec::with_capacity(cases.len());
    for p in cases {
        let t0 = Instant::now();
        solver.solve(p)?;
        times.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    times.sort_by(f64::total_cmp);
    Ok(ScalingRow {
        sweep,
        backend: backend.as_str(),
        n: cases.first().map_or(0, |p| p.n),
        levels: cases.first().map_or(0, |p| p.levels.len()),
        solves: times.len(),
        median_us: quantile(&times, 0.5),
        p99_us: quantile(&times, 0.99),
        max_us: times.last().copied().unwrap_or(0.0),
        fallbacks: solver.fallbacks(),
    })
}

/// Both sweeps with both backends.
pub fn run(quick: bool) -> Result<Vec<ScalingRow>> {
    let cycles = if quick { 200 } else { 1000 };
    let mut rows = Vec::new();
    for dof in [4, 7, 12] {
        let model = synthetic_arm(dof);
        let cases: Vec<Problem> = (0..cycles)
            .map(|k| arm_problem(&model, k))
            .collect::<Result<_>>()?;
        for b in [BackendKind::Native, BackendKind::Clarabel] {
            rows.push(time("dof", b, &cases)?);
        }
    }
    for levels in 1..=6 {
        let cases: Vec<Problem> = (0..cycles)
            .map(|k| dense_problem(8, levels, k))
            .collect::<Result<_>>()?;
        for b in [BackendKind::Native, BackendKind::Clarabel] {
            rows.push(time("levels", b, &cases)?);
        }
    }
    Ok(rows)
}

/// The scaling table.
pub fn table(rows: &[ScalingRow]) -> String {
    let mut o = format!(
        "{:<7} {:<9} {:>4} {:>6} {:>6} {:>10} {:>9} {:>9} {:>9}\n",
        "sweep", "backend", "n", "levels", "solves", "median_us", "p99_us", "max_us", "fallbacks"
    );
    for r in rows {
        o += &format!(
            "{:<7} {:<9} {:>4} {:>6} {:>6} {:>10.2} {:>9.2} {:>9.2} {:>9}\n",
            r.sweep,
            r.backend,
            r.n,
            r.levels,
            r.solves,
            r.median_us,
            r.p99_us,
            r.max_us,
            r.fallbacks
        );
    }
    o
}

/// The scaling CSV.
pub fn csv(rows: &[ScalingRow]) -> String {
    let mut o = String::from("sweep,backend,n,levels,solves,median_us,p99_us,max_us,fallbacks\n");
    for r in rows {
        o += &format!(
            "{},{},{},{},{},{:.3},{:.3},{:.3},{}\n",
            r.sweep,
            r.backend,
            r.n,
            r.levels,
            r.solves,
            r.median_us,
            r.p99_us,
            r.max_us,
            r.fallbacks
        );
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synthetic_problems_have_the_stated_shapes() {
        for dof in [4, 7, 12] {
            let m = synthetic_arm(dof);
            assert!(m.validate().is_ok());
            let p = arm_problem(&m, 3).unwrap();
            assert_eq!(p.n, 4 + dof);
            assert_eq!(p.levels.len(), 3);
            assert_eq!(p.levels[0].a.nrows(), 6);
            let s = Solver::new(BackendKind::Clarabel).solve(&p).unwrap();
            assert!(s.x.iter().zip(p.upper.iter()).all(|(x, u)| *x <= u + 1e-9));
        }
        let p = dense_problem(8, 5, 0).unwrap();
        assert_eq!((p.n, p.levels.len(), p.levels[4].a.nrows()), (8, 5, 2));
        assert_eq!(p, dense_problem(8, 5, 0).unwrap());
        assert_ne!(p.levels[0].b, dense_problem(8, 5, 7).unwrap().levels[0].b);
    }
}
