//! Hierarchical quadratic programming with strict priorities, over clarabel
//! and a native active-set solver.
//!
//! A [`Problem`] is a box on `n` variables and a stack of [`Level`]s, each a
//! least-squares task `‖A x − b‖²` with optional inequality rows
//! `l ≤ C x ≤ u`. Level `k` is minimised without changing the optimal
//! residual of any level above it (strict priority, the slack formulation
//! of Kanoun et al. and Escande et al.); the box is hard everywhere. A last
//! regularising level (`min ‖x‖²` by default) makes the answer unique.
//!
//! Backends: [`NativeHqp`] (dense hierarchical active set, warm-started,
//! allocation-free after warm-up), [`ClarabelHqp`] (one interior-point QP
//! per level, finished exactly by the active-set kernel), and two
//! baselines, [`WeightedQp`] and [`solve_nsb`]. The [`Solver`] front end
//! selects one and falls back from native to clarabel when a level fails.
//!
//! Numerical conventions: variables with `lower == upper` are fixed (an
//! equality, never a box); all-zero rows are dropped; the final `x` is
//! clipped into the box when it is outside by solver round-off only
//! (at most [`Tolerances::clip`]; the removed violation is reported in
//! [`Solution::box_violation`]).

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
