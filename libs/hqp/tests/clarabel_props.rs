//! Property tests of the clarabel HQP backend and the baselines.

mod common;

use common::{SMALL, Shape, TestRng, close, random_level, random_problem};
use hqp::{BackendKind, LevelStatus, Problem, Solver, Status};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

fn solve(p: &Problem) -> hqp::Solution {
    Solver::new(BackendKind::Clarabel).solve(p).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(common::cases(64)))]

    /// Adding or changing lower levels never changes a higher level's residual.
    #[test]
    fn strict_priority(seed in any::<u64>()) {
        let p = random_problem(seed, SMALL);
        let s = solve(&p);
        prop_assert_eq!(s.status, Status::Solved);
        let mut rng = TestRng::new(seed ^ 0xABCD);
        let keep = rng.int(1, p.levels.len());
        let mut q = p.clone();
        q.levels.truncate(keep);
        let extra = rng.int(0, 2);
        for _ in 0..extra {
            let rows = rng.int(1, 4);
            let l = random_level(&mut rng, p.n, rows, SMALL, q.levels.last());
            q.levels.push(l);
        }
        let t = solve(&q);
        prop_assert_eq!(t.status, Status::Solved);
        // Level 1 alone through a different path: one QP with the box.
        let mut one = p.clone();
        one.levels.truncate(1);
        let w = Solver::new(BackendKind::Weighted).solve(&one).unwrap();
        prop_assert!(s.levels[0].residual_norm <= w.levels[0].residual_norm + 1e-6,
            "level 1 residual {} above the single-QP optimum {}", s.levels[0].residual_norm, w.levels[0].residual_norm);
        for k in 0..keep {
            let (a, b) = (s.levels[k].residual_norm, t.levels[k].residual_norm);
            prop_assert!(close(a, b, 1e-6), "level {} residual {} vs {}", k + 1, a, b);
        }
    }

    /// The box always holds; only solver round-off is clipped.
    #[test]
    fn box_holds(seed in any::<u64>()) {
        let p = random_problem(seed, Shape { rows: (1, 8), ..SMALL });
        for backend in [BackendKind::Clarabel, BackendKind::Weighted] {
            let s = Solver::new(backend).solve(&p).unwrap();
            prop_assert!(s.box_violation <= 1e-6, "{backend:?} violation {}", s.box_violation);
            for i in 0..p.n {
                prop_assert!(s.x[i] >= p.lower[i] - 1e-9 && s.x[i] <= p.upper[i] + 1e-9);
            }
        }
    }

    /// Consistent problems without active bounds: all three methods agree.
    #[test]
    fn baselines_agree_when_exact(seed in any::<u64>()) {
        let mut rng = TestRng::new(seed);
        let n = rng.int(2, 10);
        let lo = DVector::from_fn(n, |_, _| rng.uniform(-1.5, -1.0));
        let hi = DVector::from_fn(n, |_, _| rng.uniform(1.0, 1.5));
        let xt = DVector::from_fn(n, |_, _| rng.uniform(-0.1, 0.1));
        let mut total = 0;
        let mut levels = Vec::new();
        let cap = (2 * n / 3).max(1);
        while total < cap {
            let rows = rng.int(1, 3).min(cap - total);
            let a = DMatrix::from_fn(rows, n, |_, _| rng.uniform(-1.0, 1.0));
            let b = &a * &xt;
            levels.push(hqp::Level::new(a, b));
            total += rows;
            if rng.chance(0.3) { break; }
        }
        let p = Problem::new(n, lo, hi, levels).unwrap();
        // Exact means well posed: the regularisation of the weighted QP biases
        // nearly dependent rows.
        let stack = DMatrix::from_fn(total, n, |i, j| {
            let mut r = i;
            for l in &p.levels {
                if r < l.a.nrows() { return l.a[(r, j)]; }
                r -= l.a.nrows();
            }
            0.0
        });
        prop_assume!(stack.nrows() <= n);
        let smin = stack.clone().svd(false, false).singular_values.min();
        prop_assume!(smin > 0.1);
        let h = solve(&p);
        let w = Solver::new(BackendKind::Weighted).solve(&p).unwrap();
        let s = Solver::new(BackendKind::Nsb).solve(&p).unwrap();
        prop_assert!(h.active_bounds.is_empty());
        prop_assert_eq!(s.box_violation, 0.0);
        for i in 0..n {
            prop_assert!((h.x[i] - w.x[i]).abs() < 1e-6, "weighted x[{}] {} vs {}", i, w.x[i], h.x[i]);
            prop_assert!((h.x[i] - s.x[i]).abs() < 1e-6, "nsb x[{}] {} vs {}", i, s.x[i], h.x[i]);
        }
        for k in 0..p.levels.len() {
            prop_assert!(h.levels[k].residual_norm < 1e-7);
        }
    }

    /// Rank-deficient and fully conflicting levels solve with status solved.
    #[test]
    fn degenerate_levels_solve(seed in any::<u64>()) {
        let mut rng = TestRng::new(seed);
        let n = rng.int(3, 10);
        let mut lo = DVector::from_element(n, -1.0);
        let mut hi = DVector::from_element(n, 1.0);
        lo[0] = 0.0;
        hi[0] = 0.0;
        let rows = rng.int(2, 5);
        let mut a = DMatrix::from_fn(rows, n, |_, _| rng.uniform(-1.0, 1.0));
        a.row_mut(rows - 1).fill(0.0);
        let dup = a.row(0).into_owned();
        a.row_mut(1).copy_from(&dup);
        let b = DVector::from_fn(rows, |_, _| rng.uniform(-3.0, 3.0));
        // Level 2 asks for exactly the opposite of level 1.
        let l2 = hqp::Level::new(a.clone(), -&b);
        let p = Problem::new(n, lo, hi, vec![hqp::Level::new(a, b), l2]).unwrap();
        let s = solve(&p);
        prop_assert_eq!(s.status, Status::Solved);
        for l in &s.levels {
            prop_assert!(matches!(l.status, LevelStatus::Solved | LevelStatus::Skipped));
        }
        prop_assert_eq!(s.x[0], 0.0);
    }
}

#[test]
fn bound_takes_the_unreachable_part() {
    // Level 1 wants x0 = 2 but the box stops it at 0.5; level 2 wants x1 = 0.3.
    let a1 = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
    let a2 = DMatrix::from_row_slice(1, 3, &[0.0, 1.0, 0.0]);
    let p = Problem::new(
        3,
        DVector::from_element(3, -0.5),
        DVector::from_element(3, 0.5),
        vec![
            hqp::Level::new(a1, DVector::from_element(1, 2.0)),
            hqp::Level::new(a2, DVector::from_element(1, 0.3)),
        ],
    )
    .unwrap();
    let s = solve(&p);
    assert_eq!(s.status, Status::Solved);
    assert!((s.x[0] - 0.5).abs() < 1e-12);
    assert!((s.x[1] - 0.3).abs() < 1e-9);
    assert!(s.x[2].abs() < 1e-9);
    assert!((s.levels[0].residual_norm - 1.5).abs() < 1e-9);
    assert!(s.levels[1].residual_norm < 1e-9);
    assert_eq!(s.levels[0].active_bounds, vec![0]);
}

#[test]
fn weighted_trades_priorities_and_nsb_breaks_the_box() {
    // Two conflicting one-row levels on one variable.
    let a = DMatrix::from_row_slice(1, 1, &[1.0]);
    let p = Problem::new(
        1,
        DVector::from_element(1, -1.0),
        DVector::from_element(1, 1.0),
        vec![
            hqp::Level::new(a.clone(), DVector::from_element(1, 0.8)),
            hqp::Level::new(a, DVector::from_element(1, -0.8)),
        ],
    )
    .unwrap();
    let h = solve(&p);
    assert!((h.x[0] - 0.8).abs() < 1e-9);
    let w = Solver::new(BackendKind::Weighted).solve(&p).unwrap();
    assert!(w.x[0] < 0.8 - 1e-3 && w.x[0] > 0.7);
    let mut q = p.clone();
    q.levels[0].b[0] = 3.0;
    let s = Solver::new(BackendKind::Nsb).solve(&q).unwrap();
    assert!((s.x[0] - 3.0).abs() < 1e-6);
    assert!((s.box_violation - 2.0).abs() < 1e-6);
}

#[test]
fn higher_inequality_holds_below() {
    // Level 1: x0 + x1 <= 1 (inequality only). Level 2: x0 = 1, x1 = 1.
    let c = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
    let l1 = hqp::Level::inequality_only(
        c,
        DVector::from_element(1, f64::NEG_INFINITY),
        DVector::from_element(1, 1.0),
    );
    let l2 = hqp::Level::new(DMatrix::identity(2, 2), DVector::from_element(2, 1.0));
    let p = Problem::new(
        2,
        DVector::from_element(2, -5.0),
        DVector::from_element(2, 5.0),
        vec![l1, l2],
    )
    .unwrap();
    let s = solve(&p);
    assert_eq!(s.status, Status::Solved);
    assert!(
        (s.x[0] - 0.5).abs() < 1e-9 && (s.x[1] - 0.5).abs() < 1e-9,
        "{:?}",
        s.x
    );
    assert!(s.levels[0].residual_norm < 1e-9);
    assert!((s.levels[1].residual_norm - 0.5f64.sqrt()).abs() < 1e-9);
}
