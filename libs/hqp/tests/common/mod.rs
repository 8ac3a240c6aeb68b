//! Random problem generation shared by the property tests.
#![allow(dead_code)]

use hqp::{Level, Problem};
use nalgebra::{DMatrix, DVector};
pub use uam_test_support::TestRng;

/// Shape knobs of a random problem.
#[derive(Clone, Copy, Debug)]
pub struct Shape {
    /// Range of the number of variables.
    pub n: (usize, usize),
    /// Range of the number of levels.
    pub levels: (usize, usize),
    /// Range of the rows per level.
    pub rows: (usize, usize),
    /// Whether levels may carry inequality rows.
    pub ineq: bool,
    /// Whether to add zero, duplicate, conflicting rows and locked variables.
    pub degenerate: bool,
}

/// Small mixed problems.
pub const SMALL: Shape = Shape {
    n: (2, 10),
    levels: (1, 4),
    rows: (1, 4),
    ineq: true,
    degenerate: true,
};

/// A random level with optional duplicate / zero / conflicting rows.
pub fn random_level(
    rng: &mut TestRng,
    n: usize,
    rows: usize,
    shape: Shape,
    prev: Option<&Level>,
) -> Level {
    let mut a = DMatrix::from_fn(rows, n, |_, _| rng.uniform(-1.0, 1.0));
    let mut b = DVector::from_fn(rows, |_, _| rng.uniform(-2.0, 2.0));
    if shape.degenerate {
        for r in 0..rows {
            if rng.chance(0.15) {
                a.row_mut(r).fill(0.0);
            } else if r > 0 && rng.chance(0.2) {
                let src = rng.int(0, r - 1);
                let row = a.row(src).into_owned();
                a.row_mut(r).copy_from(&row);
                if rng.chance(0.5) {
                    b[r] = b[src] + rng.uniform(-1.0, 1.0);
                }
            } else if let Some(p) = prev
                && p.a.nrows() > 0
                && rng.chance(0.2)
            {
                // A row that conflicts with a higher level.
                let src = rng.int(0, p.a.nrows() - 1);
                let row = p.a.row(src).into_owned();
                a.row_mut(r).copy_from(&row);
                b[r] = -p.b[src] + rng.uniform(-1.0, 1.0);
            }
        }
    }
    let mut level = Level::new(a, b);
    if shape.ineq && rng.chance(0.3) {
        let m = rng.int(1, 2);
        let mut c = DMatrix::from_fn(m, n, |_, _| rng.uniform(-1.0, 1.0));
        for r in 0..m {
            if rng.chance(0.4) {
                // A row on one variable (a bound-like row), any scale and sign.
                let j = rng.int(0, n - 1);
                let v = rng.uniform(0.5, 2.0) * if rng.chance(0.5) { -1.0 } else { 1.0 };
                c.row_mut(r).fill(0.0);
                c[(r, j)] = v;
            }
        }
        if rng.chance(0.25) {
            // Inequality rows only.
            level = Level::new(DMatrix::zeros(0, n), DVector::zeros(0));
        }
        let lo = DVector::from_fn(m, |_, _| {
            if rng.chance(0.3) {
                f64::NEG_INFINITY
            } else {
                rng.uniform(-1.0, 0.2)
            }
        });
        let hi = DVector::from_fn(m, |i, _| {
            if rng.chance(0.3) && lo[i].is_finite() {
                f64::INFINITY
            } else {
                lo[i].max(-1.0) + rng.uniform(0.0, 1.0)
            }
        });
        level = level.with_inequality(c, lo, hi);
    }
    level
}

/// A random box with some variables locked at 0.
pub fn random_box(rng: &mut TestRng, n: usize, degenerate: bool) -> (DVector<f64>, DVector<f64>) {
    let mut lo = DVector::from_fn(n, |_, _| rng.uniform(-1.5, -0.1));
    let mut hi = DVector::from_fn(n, |_, _| rng.uniform(0.1, 1.5));
    for i in 0..n {
        if degenerate && rng.chance(0.15) {
            lo[i] = 0.0;
            hi[i] = 0.0;
        } else if rng.chance(0.1) {
            lo[i] = f64::NEG_INFINITY;
            hi[i] = f64::INFINITY;
        }
    }
    (lo, hi)
}

/// A random problem of the given shape.
pub fn random_problem(seed: u64, shape: Shape) -> Problem {
    let mut rng = TestRng::new(seed);
    let n = rng.int(shape.n.0, shape.n.1);
    let (lo, hi) = random_box(&mut rng, n, shape.degenerate);
    let nl = rng.int(shape.levels.0, shape.levels.1);
    let mut levels: Vec<Level> = Vec::new();
    for _ in 0..nl {
        let rows = rng.int(shape.rows.0, shape.rows.1);
        let l = random_level(&mut rng, n, rows, shape, levels.last());
        levels.push(l);
    }
    Problem::new(n, lo, hi, levels).unwrap()
}

/// `|a − b| ≤ rel·max(1, |a|, |b|)`.
pub fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * 1f64.max(a.abs()).max(b.abs())
}

/// Number of proptest cases: `default`, or `HQP_PROPTEST_CASES` for a longer run.
pub fn cases(default: u32) -> u32 {
    std::env::var("HQP_PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}
