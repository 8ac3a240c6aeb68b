//! Options, statuses and the solution returned by every backend.

use std::time::Duration;

use nalgebra::DVector;

/// Which algorithm produced a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendKind {
    /// The dense hierarchical active-set solver of this crate.
    #[default]
    Native,
    /// Strict-priority HQP over clarabel, one interior-point QP per level.
    Clarabel,
    /// Baseline: one clarabel QP over the weighted sum of the levels.
    Weighted,
    /// Baseline: null-space projection with damped pseudo-inverses, no box.
    Nsb,
}

impl BackendKind {
    /// Lower-case name, as used in configuration and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Native => "native",
            Self::Clarabel => "clarabel",
            Self::Weighted => "weighted",
            Self::Nsb => "nsb",
        }
    }

    /// Parses a name produced by [`BackendKind::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "native" => Some(Self::Native),
            "clarabel" => Some(Self::Clarabel),
            "weighted" => Some(Self::Weighted),
            "nsb" => Some(Self::Nsb),
            _ => None,
        }
    }
}

/// Overall outcome of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Status {
    /// Every level solved to full accuracy.
    #[default]
    Solved,
    /// Every level produced an answer, at least one with reduced accuracy.
    Inaccurate,
    /// At least one level failed; its higher levels' answer is kept.
    Failed,
}

impl Status {
    /// Lower-case name for reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Solved => "solved",
            Self::Inaccurate => "inaccurate",
            Self::Failed => "failed",
        }
    }
}

/// Outcome of one level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LevelStatus {
    /// Solved to full accuracy.
    #[default]
    Solved,
    /// Nothing left to optimise (no free direction or no non-constant row).
    Skipped,
    /// Solved with reduced accuracy (interior-point answer not polished).
    Inaccurate,
    /// The level's QP failed; the answer of the levels above is kept.
    Failed,
}

impl LevelStatus {
    /// Lower-case name for reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Solved => "solved",
            Self::Skipped => "skipped",
            Self::Inaccurate => "inaccurate",
            Self::Failed => "failed",
        }
    }
}

/// Result of one level.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LevelReport {
    /// `sqrt(‖A x − b‖² + ‖violation of the C rows‖²)` at the final `x`.
    pub residual_norm: f64,
    /// Variables at a box bound (within [`Tolerances::active`]) after this level.
    pub active_bounds: Vec<usize>,
    /// Status of this level.
    pub status: LevelStatus,
    /// Iterations (interior-point or active-set) spent on this level.
    pub iterations: u32,
}

/// The answer of a solve.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Solution {
    /// The solution vector.
    pub x: DVector<f64>,
    /// One report per user level, in priority order.
    pub levels: Vec<LevelReport>,
    /// Variables at a box bound in the final `x`.
    pub active_bounds: Vec<usize>,
    /// Overall status.
    pub status: Status,
    /// Wall time of the solve.
    pub solve_time: Duration,
    /// Which backend produced `x`.
    pub backend: BackendKind,
    /// Number of solves of this solver that fell back to clarabel so far.
    pub fallbacks: u64,
    /// Largest box violation of `x` before clipping (0 when within the box).
    /// NSB ignores the box and reports its violation here without clipping.
    pub box_violation: f64,
}

/// What the last, regularising level minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Regularization {
    /// No regularising level: `x` may not be unique.
    Off,
    /// `min ‖x‖²` in what the user levels leave free (the default).
    #[default]
    MinNorm,
    /// `min ‖x − x_prev‖²` with the previous solve's `x` of this solver.
    TowardPrevious,
}

/// Numerical tolerances shared by the backends.
///
/// Every threshold the solvers compare against lives here, with the value
/// it has always had as the default, so that a solve with
/// `Tolerances::default()` is the reference behaviour. Relative
/// tolerances say what they are scaled by.
///
/// | field | default | decides |
/// |---|---|---|
/// | [`rank`](Self::rank) | `1e-9` | rank of carried, working and face rows |
/// | [`active`](Self::active) | `1e-9` | active bounds, violated and equality rows |
/// | [`multiplier`](Self::multiplier) | `1e-9` | strongly active rows carried down |
/// | [`clip`](Self::clip) | `1e-6` | silent clipping of the final `x` |
/// | [`warm_feasibility`](Self::warm_feasibility) | `1e-12` | acceptance of a warm start |
/// | [`zero_step`](Self::zero_step) | `1e-14` | a face step too small to take |
/// | [`blocking`](Self::blocking) | `1e-14` | rows that can block a step |
/// | [`drop_multiplier`](Self::drop_multiplier) | `1e-10` | working rows dropped for a negative multiplier |
/// | [`reference_objective`](Self::reference_objective) | `1e-7` | agreement with the interior-point objective |
/// | [`jacobi_rotation`](Self::jacobi_rotation) | `1e-15` | column pairs the Jacobi SVD rotates |
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Rank decision: after normalising each carried row to unit length, a
    /// direction counts as constrained when its pivot in the rank-revealing
    /// (column-pivoted Householder) QR exceeds this; least-squares pivots
    /// are cut at this fraction of the largest one.
    pub rank: f64,
    /// A variable within this distance (absolute, scaled by `1 + |bound|`)
    /// of a bound is reported as active.
    pub active: f64,
    /// A bound or inequality row whose multiplier exceeds this (relative to
    /// the level's gradient scale) is strongly active and carried down as an
    /// equality.
    pub multiplier: f64,
    /// Largest box violation of the final `x` that is clipped silently
    /// (solver round-off); a larger one marks the solve inaccurate.
    pub clip: f64,
    /// A warm-started point is feasible when no inequality row is violated
    /// by more than this, relative to `1 + ‖G_i‖`.
    pub warm_feasibility: f64,
    /// An active-set step with `‖p‖∞ ≤ zero_step · (1 + ‖y‖∞)` is no step:
    /// the iterate is at the minimiser of its face.
    pub zero_step: f64,
    /// A row can block an active-set step only when `G_i p` exceeds this
    /// times `‖G_i‖ ‖p‖∞` (smaller is moving along the row).
    pub blocking: f64,
    /// A working row is dropped when its multiplier is below minus this
    /// times the level's gradient scale.
    pub drop_multiplier: f64,
    /// The active-set objective may exceed the interior-point one by this,
    /// relative to `1 + |reference|`, before the level counts as inaccurate.
    pub reference_objective: f64,
    /// The Jacobi SVD rotates a column pair only when their inner product
    /// exceeds this times the product of their norms.
    pub jacobi_rotation: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            rank: 1e-9,
            active: 1e-9,
            multiplier: 1e-9,
            clip: 1e-6,
            warm_feasibility: 1e-12,
            zero_step: 1e-14,
            blocking: 1e-14,
            drop_multiplier: 1e-10,
            reference_objective: 1e-7,
            jacobi_rotation: 1e-15,
        }
    }
}

/// Options of the HQP solvers.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// The last regularising level.
    pub regularization: Regularization,
    /// Numerical tolerances.
    pub tol: Tolerances,
    /// Iteration cap of the native active-set solver per level.
    pub max_iter: u32,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            regularization: Regularization::MinNorm,
            tol: Tolerances::default(),
            max_iter: 100,
        }
    }
}
