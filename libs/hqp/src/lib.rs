//! Hierarchical quadratic programming with strict priorities, over clarabel
//! and a native active-set solver.
//!
//! A [`Problem`] is a box on `n` variables and a stack of [`Level`]s, each a
//! least-squares task `‖A x − b‖²` with optional inequality rows
//! `l ≤ C x ≤ u`. Level `k` is minimised without changing the optimal
//! residual of any level above it (strict priority, the slack formulation
//! of Kanoun et al. and Escande et al.); the box is hard everywhere. A last
//! regularising level (`min ‖x‖²` by default) makes the answer unique. The
//! crate knows matrices, bounds and levels, nothing of what they stand for.
//!
//! # Example
//!
//! The example of the crate's README (compiled and run as a doc test of
//! the README as well):
//!
//! ```
//! use hqp::{BackendKind, Level, Problem, Solution, Solver};
//! use nalgebra::{DMatrix, DVector};
//!
//! let mut p = Problem::new(
//!     3,
//!     DVector::from_element(3, -0.5),
//!     DVector::from_element(3, 0.5),
//!     vec![
//!         Level::new(DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]), DVector::from_element(1, 2.0)),
//!         Level::new(DMatrix::from_row_slice(1, 3, &[0.0, 1.0, 0.0]), DVector::from_element(1, 0.3)),
//!     ],
//! )?;
//! let mut solver = Solver::new(BackendKind::Native); // or Clarabel, Weighted, Nsb
//! let mut out = Solution::default();
//! for _cycle in 0..3 {
//!     p.levels[1].b[0] += 0.01; // update data in place each cycle
//!     solver.solve_into(&p, &mut out)?; // no allocation after warm-up (native)
//!     // out.x, out.levels[k].residual_norm, out.levels[k].active_bounds,
//!     // out.status, out.solve_time, out.backend, out.fallbacks
//! }
//! # assert_eq!(out.x[0], 0.5); // level 1 wants 2.0: held at its bound
//! # assert!((out.x[1] - 0.33).abs() < 1e-12); // level 2 met exactly
//! # Ok::<(), hqp::Error>(())
//! ```
//!
//! # Method
//!
//! Both strict-priority backends share one driver (the `hierarchy`
//! module): level `k` is solved in the null space `x = x₀ + N z` of
//! everything the levels above fixed (their task rows, their violated or
//! equality inequality rows, and the bounds and carried rows they made
//! strongly active). `N` shrinks after every level by a pivoted Householder
//! QR of the normalised new rows, so dependent, duplicate and conflicting
//! rows cost nothing. Inequality rows a level satisfies are carried down as
//! hard rows; a level's own inequality rows are least squares in their
//! violation. The driver runs four stages per level: projection of the
//! level's rows, exact shortcuts, the level QP, and the null-space update.
//!
//! # Backends
//!
//! [`NativeHqp`] (dense hierarchical active set, warm-started,
//! allocation-free after warm-up), [`ClarabelHqp`] (one interior-point QP
//! per level, finished exactly by the active-set kernel), and two
//! baselines, [`WeightedQp`] and [`solve_nsb`]. The [`Solver`] front end
//! selects one and falls back from native to clarabel when a level fails.
//!
//! # Numerical conventions
//!
//! Variables with `lower == upper` are fixed (an equality, never a box);
//! all-zero rows are dropped; the final `x` is clipped into the box when it
//! is outside by solver round-off only (at most [`Tolerances::clip`]; the
//! removed violation is reported in [`Solution::box_violation`]). Every
//! threshold the solvers compare against is a field of [`Tolerances`].

mod active_set;
mod baselines;
mod clarabel_hqp;
mod error;
mod hierarchy;
mod jacobi;
mod linalg;
mod lsqp;
mod native;
mod problem;
mod qr;
mod solution;
mod spec;

pub use baselines::{NsbOptions, WeightedOptions, WeightedQp, solve_nsb};
pub use clarabel_hqp::ClarabelHqp;
pub use error::Error;
pub use native::NativeHqp;
pub use problem::{Inequality, Level, Problem};
pub use solution::{
    BackendKind, LevelReport, LevelStatus, Options, Regularization, Solution, Status, Tolerances,
};
pub use spec::{LevelReportSpec, LevelSpec, ProblemSpec, SolutionSpec};
mod solver;
pub use solver::Solver;

/// The README's code blocks, compiled and run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
