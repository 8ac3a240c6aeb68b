//! The native backend against the clarabel backend on random problems.

mod common;

use common::{Rng, Shape, random_problem};
use hqp::{BackendKind, Problem, Solver, Status};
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
