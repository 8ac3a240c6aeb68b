//! The native backend against the clarabel backend on random problems.

mod common;

use common::{Shape, TestRng, random_problem};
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
    let mut rng = TestRng::new(seed ^ 0x5EED);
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
        let mut rng = TestRng::new(seed ^ 0xC1C1E);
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

fn unit_rows(n: usize, cols: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(cols.len(), n, |r, j| f64::from(u8::from(j == cols[r])))
}

fn both(p: &Problem) -> (hqp::Solution, hqp::Solution) {
    let a = Solver::new(BackendKind::Native).solve(p).unwrap();
    let b = Solver::new(BackendKind::Clarabel).solve(p).unwrap();
    assert_eq!(a.status, Status::Solved);
    assert_eq!(b.status, Status::Solved);
    for k in 0..p.levels.len() {
        let (ra, rb) = (a.levels[k].residual_norm, b.levels[k].residual_norm);
        assert!(
            (ra - rb).abs() < 1e-8,
            "level {} residual {ra} vs {rb}",
            k + 1
        );
    }
    for i in 0..p.n {
        assert!(
            (a.x[i] - b.x[i]).abs() < 1e-8,
            "x[{i}] {} vs {}",
            a.x[i],
            b.x[i]
        );
    }
    (a, b)
}

/// A task level whose unconstrained optimum keeps the box is solved by the
/// free step: one iteration (the QP from a cold start reports two: the
/// step, then the optimality check). One that breaks the box runs the QP.
#[test]
fn free_task_level_takes_the_unconstrained_step() {
    let n = 4;
    let a = DMatrix::from_row_slice(2, n, &[1.0, 0.5, 0.0, -0.3, 0.2, -1.0, 0.4, 0.0]);
    let boxed = |b: [f64; 2]| {
        Problem::new(
            n,
            DVector::from_element(n, -1.0),
            DVector::from_element(n, 1.0),
            vec![Level::new(a.clone(), DVector::from_column_slice(&b))],
        )
        .unwrap()
    };
    let (inside, _) = both(&boxed([0.3, -0.2]));
    assert_eq!(inside.levels[0].iterations, 1);
    assert!(inside.levels[0].residual_norm < 1e-12);
    let (outside, _) = both(&boxed([3.0, -0.2]));
    assert!(outside.levels[0].iterations >= 2);
    assert!(!outside.active_bounds.is_empty());
}

/// Violated rows of an inequality-only level that a step can meet are met
/// without a QP (no iteration, zero residual); where meeting them breaks
/// the box, the QP leaves the smallest violation.
#[test]
fn violated_inequality_level_takes_the_step_to_its_bounds() {
    let n = 3;
    let (lo, hi) = (
        DVector::from_element(n, -1.0),
        DVector::from_element(n, 1.0),
    );
    let limits = |l: f64, u: f64| {
        Level::inequality_only(
            unit_rows(n, &[0, 1]),
            DVector::from_element(2, l),
            DVector::from_element(2, u),
        )
    };
    let task = Level::new(unit_rows(n, &[2]), DVector::from_element(1, 0.4));
    let p = Problem::new(
        n,
        lo.clone(),
        hi.clone(),
        vec![limits(0.3, 0.5), task.clone()],
    )
    .unwrap();
    let (a, _) = both(&p);
    assert_eq!(a.levels[0].status, hqp::LevelStatus::Solved);
    assert_eq!(a.levels[0].iterations, 0);
    assert!(a.levels[0].residual_norm < 1e-12);
    for (i, v) in [0.3, 0.3, 0.4].iter().enumerate() {
        assert!((a.x[i] - v).abs() < 1e-12, "x[{i}] = {}", a.x[i]);
    }
    // Out of the box's reach: x0 = x1 = 1, a residual of 0.5 · √2.
    let p = Problem::new(n, lo, hi, vec![limits(1.5, 2.0), task]).unwrap();
    let (a, _) = both(&p);
    assert!(a.levels[0].iterations > 0);
    assert!((a.levels[0].residual_norm - 0.5 * 2f64.sqrt()).abs() < 1e-9);
}

/// A satisfied row on one variable, carried down, bounds the lower levels
/// as a hard row does (here it tightens the box).
#[test]
fn carried_rows_on_one_variable_bound_the_lower_levels() {
    let n = 3;
    let limit = Level::inequality_only(
        DMatrix::from_row_slice(1, n, &[0.0, 2.0, 0.0]),
        DVector::from_element(1, f64::NEG_INFINITY),
        DVector::from_element(1, 0.4),
    );
    let pull = Level::new(unit_rows(n, &[1]), DVector::from_element(1, 1.0));
    let p = Problem::new(
        n,
        DVector::from_element(n, -1.0),
        DVector::from_element(n, 1.0),
        vec![limit, pull],
    )
    .unwrap();
    let (a, _) = both(&p);
    assert!((a.x[1] - 0.2).abs() < 1e-12, "x1 = {}", a.x[1]);
    assert!((a.levels[1].residual_norm - 0.8).abs() < 1e-12);
}
