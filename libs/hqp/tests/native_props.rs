//! The native backend against the clarabel backend on random problems.

mod common;

use common::{Rng, Shape, random_problem};
use hqp::{BackendKind, Level, Problem, Solver, Status};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

const WIDE: Shape = Shape {
    n: (2, 20),
    levels: (1, 6),
    rows: (1, 6),
    ineq: true,
    degenerate: true,
};

/// Targets scaled up so that many bounds become active.
fn pushed(seed: u64) -> Problem {
    let mut p = random_problem(seed, WIDE);
    let mut rng = Rng::new(seed ^ 0x5EED);
    let scale = if rng.chance(0.5) {
        rng.uniform(2.0, 6.0)
    } else {
        1.0
    };
    for l in &mut p.levels {
        l.b *= scale;
    }
    p
}

fn compare(p: &Problem, native: &mut Solver, clarabel: &mut Solver) -> Result<(), TestCaseError> {
    let a = native.solve(p).unwrap();
    let b = clarabel.solve(p).unwrap();
    prop_assert_eq!(b.status, Status::Solved, "clarabel {:?}", b.levels);
    prop_assert_eq!(a.status, Status::Solved);
    prop_assert_eq!(a.backend, BackendKind::Native);
    for k in 0..p.levels.len() {
        let (ra, rb) = (a.levels[k].residual_norm, b.levels[k].residual_norm);
        prop_assert!(
            (ra - rb).abs() <= 1e-8 * (1.0 + rb),
            "level {}: native {} clarabel {}",
            k + 1,
            ra,
            rb
        );
    }
    for i in 0..p.n {
        prop_assert!(
            (a.x[i] - b.x[i]).abs() <= 1e-6,
            "x[{}]: native {} clarabel {}",
            i,
            a.x[i],
            b.x[i]
        );
        prop_assert!(a.x[i] >= p.lower[i] && a.x[i] <= p.upper[i]);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(common::cases(64)))]

    /// Lexicographically equal residuals and the same (unique) x.
    #[test]
    fn native_matches_clarabel(seed in any::<u64>()) {
        let p = pushed(seed);
        compare(&p, &mut Solver::new(BackendKind::Native), &mut Solver::new(BackendKind::Clarabel))?;
    }

}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(common::cases(16)))]

    /// Warm-started over a slowly varying sequence, the native answer stays
    /// the clarabel answer of every cycle.
    #[test]
    fn warm_started_sequence(seed in any::<u64>()) {
        let mut p = pushed(seed);
        let mut rng = Rng::new(seed ^ 0xC1C1E);
        let mut native = Solver::new(BackendKind::Native);
        let mut clarabel = Solver::new(BackendKind::Clarabel);
        for _ in 0..6 {
            compare(&p, &mut native, &mut clarabel)?;
            for l in &mut p.levels {
                for v in l.a.iter_mut() {
                    if *v != 0.0 {
                        *v += rng.uniform(-0.02, 0.02);
                    }
                }
                for v in l.b.iter_mut() {
                    *v += rng.uniform(-0.05, 0.05);
                }
            }
        }
        prop_assert_eq!(native.fallbacks(), 0);
    }
}

#[test]
fn capped_native_solve_falls_back_to_clarabel() {
    // Many bounds become active: more than one active-set iteration is needed.
    let p = pushed(7);
    let mut capped = Solver::with_options(
        BackendKind::Native,
        hqp::Options {
            max_iter: 1,
            ..Default::default()
        },
    );
    let mut reference = Solver::new(BackendKind::Clarabel);
    let mut fell_back = 0;
    for seed in 0..20u64 {
        let p = if seed == 0 { p.clone() } else { pushed(seed) };
        let a = capped.solve(&p).unwrap();
        let b = reference.solve(&p).unwrap();
        if a.backend == BackendKind::Clarabel {
            fell_back += 1;
            assert_eq!(a.fallbacks, capped.fallbacks());
            for i in 0..p.n {
                assert!((a.x[i] - b.x[i]).abs() < 1e-8);
            }
        }
    }
    assert!(fell_back > 0);
    assert_eq!(capped.fallbacks(), fell_back);
}

/// An inequality-only level in conflict with the box: its slack is the only
/// cost, so the face it ends on is flat in every other direction. The step
/// there must be zero, not a solve of round-off (which once sent an
/// unbounded variable to −5e13 and broke the box by 6e-3).
#[test]
fn flat_face_after_a_conflicting_inequality_level_takes_no_step() {
    let n = 6;
    let inf = f64::INFINITY;
    let lower = DVector::from_column_slice(&[-0.2865, -0.8335, -0.9704, -1.0224, -inf, -0.6129]);
    let upper = DVector::from_column_slice(&[0.3285, 0.3192, 0.6621, 0.8607, inf, 0.4494]);
    let mut c = DMatrix::zeros(1, n);
    c[(0, 5)] = 1.045;
    // Asks x5 ≤ −0.6463 / 1.045 < −0.6129, its lower bound.
    let l1 = Level::inequality_only(
        c,
        DVector::from_element(1, -0.7172),
        DVector::from_element(1, -0.6463),
    );
    let a2 = DMatrix::from_row_slice(
        3,
        n,
        &[
            -0.10, 0.51, 0.005, -0.067, 0.80, 0.040, //
            0.38, -0.24, -0.93, 1.0, -0.49, -0.32, //
            0.92, -0.88, -0.33, 0.29, 0.073, 0.074,
        ],
    );
    let l2 = Level::new(a2, DVector::from_column_slice(&[1.55, 0.23, -1.38]));
    let p = Problem::new(n, lower, upper, vec![l1, l2]).unwrap();
    let mut native = Solver::new(BackendKind::Native);
    let mut clarabel = Solver::new(BackendKind::Clarabel);
    for s in [native.solve(&p).unwrap(), clarabel.solve(&p).unwrap()] {
        assert_eq!(s.status, Status::Solved, "{:?}", s.backend);
        assert_eq!(s.box_violation, 0.0);
        assert!((s.x[5] - -0.6129).abs() < 1e-12, "x5 = {}", s.x[5]);
        assert!(s.x[4].abs() < 10.0, "x4 = {}", s.x[4]);
    }
    let (a, b) = (native.solve(&p).unwrap(), clarabel.solve(&p).unwrap());
    for k in 0..2 {
        assert!((a.levels[k].residual_norm - b.levels[k].residual_norm).abs() < 1e-8);
    }
}
