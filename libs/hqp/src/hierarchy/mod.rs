//! The strict-priority driver shared by both HQP backends.
//!
//! # Method
//!
//! Level `k` is solved in the null space of everything the levels above
//! fixed: `x = x₀ + N z` with `N` an orthonormal basis (n × p). After the
//! level, its task rows, its violated (or equality) inequality rows, the
//! carried inequality rows it made strongly active and the bounds it made
//! strongly active (positive multiplier: active at every optimum of the
//! level) are added to the fixed rows, and `N ← N · null(R N)` by a pivoted
//! Householder QR of the normalised rows with the cut [`crate::Tolerances::rank`].
//! Inequality rows a level satisfies are carried down as hard rows, the box
//! holds at every level. Because the lower levels only move inside `N`, a
//! higher level's residual cannot change, whatever the rank of its rows.
//!
//! # Stages
//!
//! [`Hierarchy::solve`] starts at the box point nearest 0 with `N` the
//! free coordinates, then runs every level (and the regularising level)
//! through these stages, one module each:
//!
//! 1. [`projection`]: the level's rows in null-space coordinates (`A N`,
//!    `C N`) and which of them still move.
//! 2. [`shortcuts`]: exact answers that skip the level QP when they apply
//!    (an inequality-only level that holds, or holds after a minimum-norm
//!    step; a task level solved exactly by its unconstrained optimum).
//! 3. [`level_qp`]: otherwise the level QP `min ½‖F y − f‖²`, `G y ≤ h`
//!    over `y = (z, v)` (`v` the slacks of the level's own inequality
//!    rows), solved by the active-set kernel from a [`Guess`]; its
//!    strongly active rows are read off the multipliers.
//! 4. [`null_space`]: what the level fixed shrinks `N`; its satisfied
//!    inequality rows are carried down (as a tighter box when on one
//!    variable).
//!
//! [`report`] then clips the final `x` into the box (round-off only) and
//! fills the per-level residuals and active bounds.
//!
//! # Workspace
//!
//! All buffers live in [`Hierarchy`] and only grow: a solve of a shape seen
//! before does not allocate. Matrices are dense and column-major; `n` is
//! the number of variables, `p` the current null-space dimension.

// Dense kernels index several buffers with one loop variable.
#![allow(clippy::needless_range_loop)]

mod level_qp;
mod null_space;
mod projection;
mod report;
mod shortcuts;

use std::time::Instant;

use crate::active_set::QpWork;
use crate::{
    Inequality, Level, LevelReport, LevelStatus, Options, Problem, Regularization, Solution, Status,
};

pub(crate) use report::{push_active, residual};

/// An inequality row of a level: row `row` of level `level`'s `C`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct RowRef {
    /// Index of the level in the problem.
    pub level: u32,
    /// Row of that level's inequality matrix `C`.
    pub row: u32,
}

/// What a row of the level QP's `G` stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Tag {
    /// Upper bound of variable `i`.
    BoxUpper(u32),
    /// Lower bound of variable `i`.
    BoxLower(u32),
    /// Upper side of own inequality row `r`.
    OwnUpper(u32),
    /// Lower side of own inequality row `r`.
    OwnLower(u32),
    /// Upper side of an inequality row carried from above.
    CarriedUpper(RowRef),
    /// Lower side of an inequality row carried from above.
    CarriedLower(RowRef),
}

/// What a [`Guess`] reports about a level.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct GuessInfo {
    /// Iterations the guess spent (interior-point iterations).
    pub iterations: u32,
    /// An independent optimal objective to check the active-set answer against.
    pub reference_objective: Option<f64>,
}

/// Supplies working-set guesses to the level solver.
pub(crate) trait Guess {
    /// Called with the level QP filled and `qp.working_set` empty; may push
    /// row indices of a guessed working set into it.
    fn guess(&mut self, level: usize, qp: &mut QpWork, tags: &[Tag]) -> GuessInfo;
    /// Called after a successful level solve with its final working set.
    fn remember(&mut self, level: usize, qp: &QpWork, tags: &[Tag]);
    /// True when level `level` is expected to end with no active row (its
    /// unconstrained optimum is then tried first, without a level QP).
    fn expects_free(&self, _level: usize) -> bool {
        false
    }
    /// True when exact shortcuts may replace a level QP.
    fn shortcuts(&self) -> bool {
        false
    }
}

/// One level's data, or the regularising level `‖x − x_ref‖²`.
#[derive(Clone, Copy)]
enum LevelData<'a> {
    /// A level of the problem.
    User(&'a Level),
    /// The last, regularising level (identity rows, target `x_ref`).
    Regularizing,
}

impl LevelData<'_> {
    /// Number of task rows (`n` for the regularising level).
    fn rows(&self, n: usize) -> usize {
        match self {
            LevelData::User(l) => l.a.nrows(),
            LevelData::Regularizing => n,
        }
    }

    /// The level's inequality rows, if any.
    fn ineq(&self) -> Option<&Inequality> {
        match self {
            LevelData::User(l) => l.ineq.as_ref(),
            LevelData::Regularizing => None,
        }
    }
}

/// How one level ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct LevelOutcome {
    /// The level's status.
    status: LevelStatus,
    /// Iterations spent (active-set plus interior-point).
    iterations: u32,
}

impl LevelOutcome {
    fn new(status: LevelStatus, iterations: u32) -> Self {
        Self { status, iterations }
    }
}

/// Signed distance of `x` to the interval `[l, u]` (0 inside).
fn dist(x: f64, l: f64, u: f64) -> f64 {
    if x < l {
        x - l
    } else if x > u {
        x - u
    } else {
        0.0
    }
}

/// `C_r x` for row `r` of the inequality rows `iq`.
fn c_row_dot(iq: &Inequality, r: usize, x: &[f64]) -> f64 {
    let m = iq.c.nrows();
    let c = iq.c.as_slice();
    x.iter().enumerate().map(|(j, xj)| c[j * m + r] * xj).sum()
}

/// True when row `r` of `iq` has both sides finite and within `tol`
/// (relative to `1 + |upper|`): an equality row.
fn is_equality(iq: &Inequality, r: usize, tol: f64) -> bool {
    iq.upper[r].is_finite()
        && iq.lower[r].is_finite()
        && iq.upper[r] - iq.lower[r] <= tol * (1.0 + iq.upper[r].abs())
}

fn grow(v: &mut Vec<f64>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

/// Workspace of the hierarchical driver.
#[derive(Debug, Default, Clone)]
pub(crate) struct Hierarchy {
    /// Current iterate `x` (n): the answer of the levels solved so far.
    x: Vec<f64>,
    /// Target of the regularising level `‖x − x_ref‖²` (n): 0, or the
    /// previous answer with [`Regularization::TowardPrevious`].
    x_ref: Vec<f64>,
    /// Lower side of the box (n), tightened by carried inequality rows on
    /// a single variable.
    box_lower: Vec<f64>,
    /// Upper side of the box (n), tightened likewise.
    box_upper: Vec<f64>,
    /// Orthonormal basis `N` of the directions the levels above leave free
    /// (n × p, column `c` is `null_basis[c·n..(c+1)·n]`).
    null_basis: Vec<f64>,
    /// The next basis `N · Q[:, rank..]` while it is built, then swapped
    /// with `null_basis` (n × n).
    next_basis: Vec<f64>,
    /// Null-space dimension `p`: the number of columns of `null_basis`.
    null_dim: usize,
    /// `fixed[i]`: variable `i` cannot move, by `lower == upper` or by a
    /// bound a level above made strongly active (n).
    fixed: Vec<bool>,
    /// Satisfied inequality rows of the levels above, carried down as hard
    /// rows of every lower level.
    carried: Vec<RowRef>,
    /// Carried rows the current level made strongly active: fixed in the
    /// null space, then no longer carried.
    pinned_rows: Vec<RowRef>,
    /// Variables whose bound the current level made strongly active: fixed
    /// in the null space.
    pinned_vars: Vec<usize>,
    /// The current level's own inequality rows that still move and have a
    /// finite side; entry `j` owns slack `v_j` of the level QP.
    own_rows: Vec<u32>,
    /// The current level's task rows that still move: the objective rows
    /// of the level QP, in order.
    task_rows: Vec<u32>,
    /// Meaning of each row of the level QP's `G`.
    g_tags: Vec<Tag>,
    /// One row of an inequality matrix in x-space (n), scratch.
    x_row: Vec<f64>,
    /// One row projected onto the null space (p), scratch of the level QP.
    projected_row: Vec<f64>,
    /// `A N` of the current level (rows × p, leading dimension rows).
    a_null: Vec<f64>,
    /// Norms `‖A_r‖` of the current level's task rows in x-space (rows).
    a_row_norms: Vec<f64>,
    /// `‖A_r N‖²` of the current level's task rows (rows).
    a_null_norms_sq: Vec<f64>,
    /// `C N` of the current level (m × p, leading dimension m).
    c_null: Vec<f64>,
    /// Norms `‖C_r‖` of the current level's inequality rows (m).
    c_row_norms: Vec<f64>,
    /// Normalised, projected rows as columns (`(R N)ᵀ`, p × r): the rows a
    /// level fixes, or those of an exact step; replaced in place by their
    /// pivoted QR factors (an exact step's factors serve the null-space
    /// update of the same level).
    rows_qr: Vec<f64>,
    /// Householder scalars of `rows_qr` (n).
    qr_tau: Vec<f64>,
    /// Column order of `rows_qr`.
    qr_perm: Vec<usize>,
    /// Column norms, scratch of the pivoted QR.
    qr_col_norms: Vec<f64>,
    /// Targets `d` of an exact step `Mᵀ z = d`, normalised, in column order.
    step_targets: Vec<f64>,
    /// The exact step `z` in null-space coordinates (p).
    null_step: Vec<f64>,
    /// `x + N z` of an exact step (n), adopted when it keeps every row.
    x_candidate: Vec<f64>,
    /// `A x` of the current level at the current `x` (rows).
    a_x: Vec<f64>,
    /// `Q e_c`, one column of the null-space update (p).
    basis_coeffs: Vec<f64>,
    /// Scratch of the level QP's warm start (`n + m`).
    qp_scratch: Vec<f64>,
    /// The level QP, boxed so that it moves out and back as one pointer.
    level_qp: Option<Box<QpWork>>,
}

impl Hierarchy {
    /// Grows every buffer to the sizes of `p`.
    fn ensure(&mut self, p: &Problem) {
        let n = p.n;
        let ctot = p.total_ineq_rows();
        let cmax = p.max_ineq_rows();
        let rmax = p.max_task_rows().max(n);
        grow(&mut self.x, n);
        grow(&mut self.x_ref, n);
        grow(&mut self.box_lower, n);
        grow(&mut self.box_upper, n);
        grow(&mut self.null_basis, n * n);
        grow(&mut self.next_basis, n * n);
        grow(&mut self.x_row, n);
        grow(&mut self.projected_row, n);
        let rows_fixed = rmax + cmax + n + ctot;
        grow(&mut self.rows_qr, rows_fixed * n);
        grow(&mut self.a_null, rmax * n);
        grow(&mut self.a_row_norms, rmax);
        grow(&mut self.a_null_norms_sq, rmax);
        grow(&mut self.c_null, cmax.max(1) * n);
        grow(&mut self.c_row_norms, cmax.max(1));
        grow(&mut self.qr_tau, n);
        grow(&mut self.qr_col_norms, rows_fixed);
        grow(&mut self.null_step, n);
        grow(&mut self.basis_coeffs, n);
        grow(&mut self.a_x, rmax);
        grow(&mut self.x_candidate, n);
        if self.qr_perm.len() < rows_fixed {
            self.qr_perm.resize(rows_fixed, 0);
        }
        grow(&mut self.step_targets, n + cmax);
        grow(&mut self.qp_scratch, n + cmax);
        if self.fixed.len() < n {
            self.fixed.resize(n, false);
        }
        let mi = 2 * (n + cmax + ctot);
        for (v, cap) in [(&mut self.carried, ctot), (&mut self.pinned_rows, ctot)] {
            if v.capacity() < cap {
                v.reserve(cap);
            }
        }
        if self.pinned_vars.capacity() < n {
            self.pinned_vars.reserve(n);
        }
        if self.own_rows.capacity() < cmax {
            self.own_rows.reserve(cmax);
        }
        if self.task_rows.capacity() < rmax {
            self.task_rows.reserve(rmax);
        }
        if self.g_tags.capacity() < mi {
            self.g_tags.reserve(mi);
        }
        self.level_qp
            .get_or_insert_with(Box::default)
            .reserve(n + cmax, rmax + cmax, mi);
    }

    /// Upper bound of the working-set size of any level of `p`.
    pub fn max_unknowns(p: &Problem) -> usize {
        p.n + p.max_ineq_rows()
    }

    /// Solves `prob` into `out`. `x_prev` is the reference of
    /// [`Regularization::TowardPrevious`].
    pub fn solve<G: Guess>(
        &mut self,
        prob: &Problem,
        opts: &Options,
        x_prev: Option<&[f64]>,
        guess: &mut G,
        out: &mut Solution,
    ) -> Status {
        let start = Instant::now();
        self.ensure(prob);
        let n = prob.n;
        let tol = opts.tol;
        let nlev = prob.levels.len();
        let reg = opts.regularization != Regularization::Off;
        // Start: fixed variables at their value, the others at the box point nearest 0.
        self.carried.clear();
        self.null_dim = 0;
        for i in 0..n {
            self.fixed[i] = prob.lower[i] == prob.upper[i];
            self.x[i] = 0.0_f64.clamp(prob.lower[i], prob.upper[i]);
            self.box_lower[i] = prob.lower[i];
            self.box_upper[i] = prob.upper[i];
            self.x_ref[i] = match (opts.regularization, x_prev) {
                (Regularization::TowardPrevious, Some(xp)) if xp.len() == n => xp[i],
                _ => 0.0,
            };
        }
        self.null_basis[..n * n].fill(0.0);
        for i in 0..n {
            if !self.fixed[i] {
                self.null_basis[self.null_dim * n + i] = 1.0;
                self.null_dim += 1;
            }
        }
        if out.levels.len() > nlev {
            out.levels.truncate(nlev);
        }
        while out.levels.len() < nlev {
            out.levels.push(LevelReport::default());
        }
        let mut status = Status::Solved;
        let total = nlev + usize::from(reg);
        for k in 0..total {
            let lv = if k < nlev {
                LevelData::User(&prob.levels[k])
            } else {
                LevelData::Regularizing
            };
            let outcome = self.solve_level(prob, opts, k, lv, guess);
            if k < nlev {
                let rep = &mut out.levels[k];
                rep.status = outcome.status;
                rep.iterations = outcome.iterations;
                rep.active_bounds.clear();
                if rep.active_bounds.capacity() < n {
                    rep.active_bounds.reserve(n);
                }
                push_active(prob, &self.x[..n], tol.active, &mut rep.active_bounds);
            }
            match outcome.status {
                LevelStatus::Failed => status = Status::Failed,
                LevelStatus::Inaccurate if status == Status::Solved => status = Status::Inaccurate,
                _ => {}
            }
        }
        self.finish(prob, &tol, status, out);
        out.solve_time = start.elapsed();
        out.status
    }

    /// Runs level `k` through the stages: projection, a shortcut or the
    /// level QP, then (except for the regularising level) the null-space
    /// update.
    fn solve_level<G: Guess>(
        &mut self,
        prob: &Problem,
        opts: &Options,
        k: usize,
        lv: LevelData<'_>,
        guess: &mut G,
    ) -> LevelOutcome {
        let n = prob.n;
        let tol = opts.tol;
        let pd = self.null_dim;
        let is_reg = matches!(lv, LevelData::Regularizing);
        self.pinned_vars.clear();
        self.pinned_rows.clear();
        if let LevelData::User(l) = lv
            && l.a.nrows() == 0
            && let Some(iq) = &l.ineq
            && self.settle_ineq_level(prob, iq, guess.shortcuts(), tol.rank, tol.active)
        {
            // Inequality rows only, all satisfied (from the start or after
            // the step) and none an equality: the level's optimum (no
            // slack) is the current x, every multiplier is zero, nothing is
            // fixed; the rows are carried down.
            self.finish_carry(prob, k, tol.active);
            let status = if pd == 0 {
                LevelStatus::Skipped
            } else {
                LevelStatus::Solved
            };
            return LevelOutcome::new(status, 0);
        }
        self.project_level(lv, n, tol.rank);
        let nv = self.own_rows.len();
        // Set when the free step factorised the level's rows as the
        // null-space update needs them (this many columns of `rows_qr`).
        let mut factored = None;
        let outcome = if pd == 0 || (self.task_rows.is_empty() && nv == 0) {
            LevelOutcome::new(LevelStatus::Skipped, 0)
        } else if let LevelData::User(l) = lv
            && l.ineq.is_none()
            && self.task_rows.len() <= pd
            && guess.expects_free(k)
            && self.try_free_step(prob, l, tol.rank)
        {
            factored = Some(self.task_rows.len());
            LevelOutcome::new(LevelStatus::Solved, 1)
        } else if self.task_rows.is_empty() && self.own_rows_hold(lv, n) {
            // Inequality rows only, all satisfied: the level's optimum (no
            // slack) is the current x, where every multiplier is zero.
            LevelOutcome::new(LevelStatus::Solved, 0)
        } else {
            self.solve_level_qp(prob, opts, k, lv, guess)
        };
        if is_reg {
            return outcome;
        }
        self.fix_rows(prob, k, lv, factored, tol.rank, tol.active);
        outcome
    }
}
