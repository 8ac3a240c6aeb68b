//! The strict-priority driver shared by both HQP backends.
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
//! The level QP `min ½‖F y − f‖²`, `G y ≤ h` over `y = (z, v)` (`v` the
//! slacks of the level's own inequality rows) is solved by the active-set
//! kernel; a [`Guess`] supplies the working-set guess (the previous cycle's
//! for the native backend, an interior-point solve for clarabel). All
//! buffers only grow: a solve of a shape seen before does not allocate.
//!
//! Exact shortcuts skip the level QP (native backend; the first also for
//! clarabel). An inequality-only level whose rows all hold (none an
//! equality) has its optimum, zero, at the current `x`; where some rows
//! are violated, the minimum-norm step in the null space that puts each on
//! the bound it breaks reaches that optimum when it keeps every other row,
//! the box and the carried rows. A task level without inequality rows that ended free in the last
//! cycle (the guess says so) is first solved unconstrained: when its rows,
//! normalised and projected, have full rank, `A x = b` has an exact
//! minimum-norm solution in the null space, found through the same pivoted
//! QR the null-space update needs; if it keeps the box and the carried
//! rows it is the level's optimum, else the QP runs. Inequality rows on a
//! single variable that a level carries down tighten the box instead of
//! adding rows.

// Dense kernels index several buffers with one loop variable.
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use crate::active_set::{QpOutcome, QpResult, QpWork, axpy, dot};
use crate::qr::{apply_q, qr_pivot, solve_upper_t};
use crate::{
    Inequality, Level, LevelReport, LevelStatus, Options, Problem, Regularization, Solution, Status,
};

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
    /// Upper side of row `r` of level `k`, carried from above.
    CarriedUpper(u32, u32),
    /// Lower side of row `r` of level `k`, carried from above.
    CarriedLower(u32, u32),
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
    /// Called with the level QP filled and `qp.working_set` empty; may push row
    /// indices of a guessed working set into `qp.working_set`.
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
enum Lv<'a> {
    User(&'a Level),
    Reg,
}

impl Lv<'_> {
    fn rows(&self, n: usize) -> usize {
        match self {
            Lv::User(l) => l.a.nrows(),
            Lv::Reg => n,
        }
    }
    fn ineq(&self) -> Option<&Inequality> {
        match self {
            Lv::User(l) => l.ineq.as_ref(),
            Lv::Reg => None,
        }
    }
}

fn dist(x: f64, l: f64, u: f64) -> f64 {
    if x < l {
        x - l
    } else if x > u {
        x - u
    } else {
        0.0
    }
}

fn c_row_dot(iq: &Inequality, r: usize, x: &[f64]) -> f64 {
    let m = iq.c.nrows();
    let c = iq.c.as_slice();
    x.iter().enumerate().map(|(j, xj)| c[j * m + r] * xj).sum()
}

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
    x: Vec<f64>,
    xref: Vec<f64>,
    /// The box, tightened by the carried inequality rows on one variable.
    lo: Vec<f64>,
    hi: Vec<f64>,
    nb: Vec<f64>,
    nb2: Vec<f64>,
    p: usize,
    fixed: Vec<bool>,
    carried: Vec<(u32, u32)>,
    pinned: Vec<(u32, u32)>,
    units: Vec<usize>,
    own: Vec<u32>,
    obj: Vec<u32>,
    tags: Vec<Tag>,
    row: Vec<f64>,
    rn: Vec<f64>,
    an: Vec<f64>,
    anorm: Vec<f64>,
    cn: Vec<f64>,
    cnorm: Vec<f64>,
    rt: Vec<f64>,
    tau: Vec<f64>,
    perm: Vec<usize>,
    norms: Vec<f64>,
    col: Vec<f64>,
    ax: Vec<f64>,
    y0: Vec<f64>,
    /// The level QP, boxed so that it moves out and back as one pointer.
    qp: Option<Box<QpWork>>,
}

impl Hierarchy {
    fn ensure(&mut self, p: &Problem) {
        let n = p.n;
        let ctot = p.total_ineq_rows();
        let cmax = p.max_ineq_rows();
        let rmax = p.max_task_rows().max(n);
        grow(&mut self.x, n);
        grow(&mut self.xref, n);
        grow(&mut self.lo, n);
        grow(&mut self.hi, n);
        grow(&mut self.nb, n * n);
        grow(&mut self.nb2, n * n);
        grow(&mut self.row, n.max(cmax) + n);
        let rows_fixed = rmax + cmax + n + ctot;
        grow(&mut self.rn, rows_fixed * n);
        grow(&mut self.rt, rows_fixed * n);
        grow(&mut self.an, rmax * n);
        grow(&mut self.anorm, rmax);
        grow(&mut self.cn, cmax.max(1) * n);
        grow(&mut self.cnorm, cmax.max(1));
        grow(&mut self.tau, n);
        grow(&mut self.norms, rows_fixed);
        grow(&mut self.col, rmax);
        grow(&mut self.ax, rmax);
        if self.perm.len() < rows_fixed {
            self.perm.resize(rows_fixed, 0);
        }
        grow(&mut self.y0, n + cmax);
        if self.fixed.len() < n {
            self.fixed.resize(n, false);
        }
        let mi = 2 * (n + cmax + ctot);
        for (v, cap) in [(&mut self.carried, ctot), (&mut self.pinned, ctot)] {
            if v.capacity() < cap {
                v.reserve(cap);
            }
        }
        if self.units.capacity() < n {
            self.units.reserve(n);
        }
        if self.own.capacity() < cmax {
            self.own.reserve(cmax);
        }
        if self.obj.capacity() < rmax {
            self.obj.reserve(rmax);
        }
        if self.tags.capacity() < mi {
            self.tags.reserve(mi);
        }
        self.qp
            .get_or_insert_with(Box::default)
            .reserve(n + cmax, rmax + cmax, mi);
    }

    /// Upper bound of the working-set size of any level of `p`.
    pub fn max_unknowns(p: &Problem) -> usize {
        p.n + p.max_ineq_rows()
    }

    /// `out_c = Σ_j row_j N[j, c]` for c < p.
    fn project(&self, n: usize, row: &[f64], out: &mut [f64]) {
        for (o, ncol) in out.iter_mut().zip(self.nb.chunks_exact(n)).take(self.p) {
            *o = dot(&row[..n], ncol);
        }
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
        self.p = 0;
        for i in 0..n {
            self.fixed[i] = prob.lower[i] == prob.upper[i];
            self.x[i] = 0.0_f64.clamp(prob.lower[i], prob.upper[i]);
            self.lo[i] = prob.lower[i];
            self.hi[i] = prob.upper[i];
            self.xref[i] = match (opts.regularization, x_prev) {
                (Regularization::TowardPrevious, Some(xp)) if xp.len() == n => xp[i],
                _ => 0.0,
            };
        }
        self.nb[..n * n].fill(0.0);
        for i in 0..n {
            if !self.fixed[i] {
                self.nb[self.p * n + i] = 1.0;
                self.p += 1;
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
                Lv::User(&prob.levels[k])
            } else {
                Lv::Reg
            };
            let ls = self.solve_level(prob, opts, k, lv, guess);
            if k < nlev {
                let rep = &mut out.levels[k];
                rep.status = ls.0;
                rep.iterations = ls.1;
                rep.active_bounds.clear();
                if rep.active_bounds.capacity() < n {
                    rep.active_bounds.reserve(n);
                }
                push_active(prob, &self.x[..n], tol.active, &mut rep.active_bounds);
            }
            match ls.0 {
                LevelStatus::Failed => status = Status::Failed,
                LevelStatus::Inaccurate if status == Status::Solved => status = Status::Inaccurate,
                _ => {}
            }
        }
        // Final answer, clipped into the box (round-off only, see crate docs).
        if out.x.len() != n {
            out.x = nalgebra::DVector::zeros(n);
        }
        let mut worst = 0.0_f64;
        for i in 0..n {
            let d = dist(self.x[i], prob.lower[i], prob.upper[i]);
            worst = worst.max(d.abs());
            out.x[i] = self.x[i].clamp(prob.lower[i], prob.upper[i]);
        }
        if worst > tol.clip && status == Status::Solved {
            status = Status::Inaccurate;
        }
        for k in 0..nlev {
            out.levels[k].residual_norm = residual(&prob.levels[k], out.x.as_slice());
        }
        out.active_bounds.clear();
        if out.active_bounds.capacity() < n {
            out.active_bounds.reserve(n);
        }
        push_active(prob, out.x.as_slice(), tol.active, &mut out.active_bounds);
        out.status = status;
        out.box_violation = worst;
        out.solve_time = start.elapsed();
        status
    }

    /// Builds and solves level `k`, then shrinks the null space.
    fn solve_level<G: Guess>(
        &mut self,
        prob: &Problem,
        opts: &Options,
        k: usize,
        lv: Lv<'_>,
        guess: &mut G,
    ) -> (LevelStatus, u32) {
        let n = prob.n;
        let tol = opts.tol;
        let pd = self.p;
        let is_reg = matches!(lv, Lv::Reg);
        self.units.clear();
        self.pinned.clear();
        if let Lv::User(l) = lv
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
            return (status, 0);
        }
        // A N and C N once per level (reused by the QP and the null-space update).
        let rows = lv.rows(n);
        match lv {
            Lv::User(l) => {
                times_n(l.a.as_slice(), rows, n, &self.nb, pd, &mut self.an);
                row_norms(l.a.as_slice(), rows, n, &mut self.anorm);
            }
            Lv::Reg => {
                self.an[..n * pd].copy_from_slice(&self.nb[..n * pd]);
                self.anorm[..n].fill(1.0);
            }
        }
        if let Some(iq) = lv.ineq() {
            let m = iq.c.nrows();
            times_n(iq.c.as_slice(), m, n, &self.nb, pd, &mut self.cn);
            row_norms(iq.c.as_slice(), m, n, &mut self.cnorm);
        }
        // Objective rows that still move.
        self.obj.clear();
        if rows > 0 {
            let np2 = &mut self.col[..rows];
            np2.fill(0.0);
            for col in self.an[..rows * pd].chunks_exact(rows) {
                for (o, v) in np2.iter_mut().zip(col) {
                    *o += v * v;
                }
            }
            for r in 0..rows {
                let nx = self.anorm[r];
                if nx > 0.0 && np2[r].sqrt() > tol.rank * nx {
                    self.obj.push(r as u32);
                }
            }
        }
        // Own inequality rows that still move and have a finite side.
        self.own.clear();
        if let Some(iq) = lv.ineq() {
            let m = iq.c.nrows();
            for r in 0..m {
                let nx = self.cnorm[r];
                if nx == 0.0 || !(iq.lower[r].is_finite() || iq.upper[r].is_finite()) {
                    continue;
                }
                let np = (0..pd)
                    .map(|c| self.cn[c * m + r].powi(2))
                    .sum::<f64>()
                    .sqrt();
                if np > tol.rank * nx {
                    self.own.push(r as u32);
                }
            }
        }
        let nv = self.own.len();
        // Set when the free step factorised the level's rows as the
        // null-space update needs them (this many columns of `rt`).
        let mut factored = None;
        let (status, iters) = if pd == 0 || (self.obj.is_empty() && nv == 0) {
            (LevelStatus::Skipped, 0)
        } else if let Lv::User(l) = lv
            && l.ineq.is_none()
            && self.obj.len() <= pd
            && guess.expects_free(k)
            && self.try_free_step(prob, l, tol.rank)
        {
            factored = Some(self.obj.len());
            (LevelStatus::Solved, 1)
        } else if self.obj.is_empty() && self.own_rows_hold(lv, n) {
            // Inequality rows only, all satisfied: the level's optimum (no
            // slack) is the current x, where every multiplier is zero.
            (LevelStatus::Solved, 0)
        } else {
            self.build_and_solve(prob, opts, k, lv, guess)
        };
        if is_reg {
            return (status, iters);
        }
        self.fix_rows(prob, k, lv, factored, tol.rank, tol.active);
        (status, iters)
    }

    /// Tries the level's unconstrained optimum: with its rows (normalised,
    /// projected) of full rank, `A x = b` has an exact minimum-norm solution
    /// in the null space; when that keeps the box and the carried rows, it
    /// is the level's optimum with no active row, and `x` moves. The
    /// factorisation left in `rt` is the one the null-space update needs.
    fn try_free_step(&mut self, prob: &Problem, l: &Level, rank_tol: f64) -> bool {
        let n = prob.n;
        let pd = self.p;
        let rows = l.a.nrows();
        let a = l.a.as_slice();
        // Columns of (D A N)ᵀ, as the null-space update builds them, and
        // the targets D (b − A x).
        for (q, &r) in self.obj.iter().enumerate() {
            let r = r as usize;
            let inv = 1.0 / self.anorm[r];
            for (c, v) in self.rt[q * pd..(q + 1) * pd].iter_mut().enumerate() {
                *v = self.an[c * rows + r] * inv;
            }
            let ax: f64 = self.x[..n]
                .iter()
                .enumerate()
                .map(|(j, xj)| a[j * rows + r] * xj)
                .sum();
            self.y0[q] = (l.b[r] - ax) * inv;
        }
        if !self.exact_step(prob, self.obj.len(), rank_tol) {
            return false;
        }
        self.x[..n].copy_from_slice(&self.ax[..n]);
        true
    }

    /// An inequality-only level: true when its optimum (no slack, every
    /// multiplier zero) is at `x`, as it is, or, with `step`, after the
    /// minimum-norm step in the null space that puts each violated row on
    /// the bound it breaks, when that keeps every row of the level, the box
    /// and the carried rows (`x` then moves). False with an equality row.
    fn settle_ineq_level(
        &mut self,
        prob: &Problem,
        iq: &Inequality,
        step: bool,
        rank_tol: f64,
        act_tol: f64,
    ) -> bool {
        let n = prob.n;
        let pd = self.p;
        let m = iq.c.nrows();
        if (0..m).any(|r| is_equality(iq, r, act_tol)) {
            return false;
        }
        let c = iq.c.as_slice();
        // Violated rows, normalised and projected, as columns of rt, with
        // their normalised distances to the bound they break.
        let mut k = 0;
        for r in 0..m {
            let d = dist(c_row_dot(iq, r, &self.x[..n]), iq.lower[r], iq.upper[r]);
            if d == 0.0 {
                continue;
            }
            if !step || k == pd {
                return false;
            }
            let nx = (0..n).map(|j| c[j * m + r].powi(2)).sum::<f64>().sqrt();
            if nx == 0.0 {
                return false;
            }
            for j in 0..n {
                self.row[j] = c[j * m + r] / nx;
            }
            let col = &mut self.rt[k * pd..(k + 1) * pd];
            for (v, ncol) in col.iter_mut().zip(self.nb.chunks_exact(n)) {
                *v = dot(&self.row[..n], ncol);
            }
            self.y0[k] = -d / nx;
            k += 1;
        }
        if k == 0 {
            return true;
        }
        if !self.exact_step(prob, k, rank_tol) {
            return false;
        }
        let xn = &self.ax[..n];
        for r in 0..m {
            let cx = c_row_dot(iq, r, xn);
            if dist(cx, iq.lower[r], iq.upper[r]).abs() > act_tol * (1.0 + cx.abs()) {
                return false;
            }
        }
        self.x[..n].copy_from_slice(&self.ax[..n]);
        true
    }

    /// The minimum-norm step `z` in the null space with `Mᵀ z = d` for the
    /// `k` columns of `M` in `rt` (normalised rows, projected) and their
    /// targets `d` in `y0` (column order), by a pivoted QR of `M` left in
    /// `rt`. When the columns have full rank and `x + N z` keeps the box
    /// and the carried rows, leaves `x + N z` in `ax` and returns true.
    fn exact_step(&mut self, prob: &Problem, k: usize, rank_tol: f64) -> bool {
        let n = prob.n;
        let pd = self.p;
        if k == 0 || k > pd {
            return false;
        }
        let rank = qr_pivot(
            &mut self.rt[..pd * k],
            pd,
            k,
            &mut self.tau,
            &mut self.perm,
            &mut self.norms,
            rank_tol,
            1.0,
        );
        if rank < k {
            return false;
        }
        // M P = Q R: Rᵀ w = Pᵀ d, z = Q [w; 0].
        let t = &mut self.col[..pd];
        t.fill(0.0);
        for (q, v) in t.iter_mut().enumerate().take(k) {
            *v = self.y0[self.perm[q]];
        }
        solve_upper_t(&self.rt[..pd * k], pd, k, t);
        apply_q(&self.rt[..pd * k], pd, k, &self.tau, t);
        let xn = &mut self.ax[..n];
        xn.copy_from_slice(&self.x[..n]);
        for (&zc, ncol) in t.iter().zip(self.nb.chunks_exact(n)) {
            if zc != 0.0 {
                axpy(zc, ncol, xn);
            }
        }
        for i in 0..n {
            let inside = xn[i] >= self.lo[i] && xn[i] <= self.hi[i];
            if !self.fixed[i] && !inside {
                return false;
            }
        }
        self.carried.iter().all(|&(kk, r)| {
            prob.levels[kk as usize].ineq.as_ref().is_none_or(|q| {
                let r = r as usize;
                dist(c_row_dot(q, r, xn), q.lower[r], q.upper[r]) == 0.0
            })
        })
    }

    /// True when `x` satisfies every own inequality row that still moves.
    fn own_rows_hold(&self, lv: Lv<'_>, n: usize) -> bool {
        let Some(iq) = lv.ineq() else {
            return true;
        };
        self.own.iter().all(|&r| {
            let r = r as usize;
            dist(c_row_dot(iq, r, &self.x[..n]), iq.lower[r], iq.upper[r]) == 0.0
        })
    }

    fn build_and_solve<G: Guess>(
        &mut self,
        prob: &Problem,
        opts: &Options,
        k: usize,
        lv: Lv<'_>,
        guess: &mut G,
    ) -> (LevelStatus, u32) {
        let n = prob.n;
        let tol = opts.tol;
        let pd = self.p;
        let nv = self.own.len();
        let ny = pd + nv;
        let nobj = self.obj.len();
        let mf = nobj + nv;
        // Count inequality rows.
        let mut mi = 0;
        if let Some(iq) = lv.ineq() {
            for &r in &self.own {
                mi += usize::from(iq.upper[r as usize].is_finite())
                    + usize::from(iq.lower[r as usize].is_finite());
            }
        }
        for i in 0..n {
            if !self.fixed[i] {
                mi += usize::from(self.hi[i].is_finite()) + usize::from(self.lo[i].is_finite());
            }
        }
        for &(kk, r) in &self.carried {
            if let Some(iq) = &prob.levels[kk as usize].ineq {
                let r = r as usize;
                mi += usize::from(iq.upper[r].is_finite()) + usize::from(iq.lower[r].is_finite());
            }
        }
        let mut qp = self.qp.take().unwrap_or_default();
        qp.reset(ny, mf, mi);
        qp.tol = tol;
        self.fill_level_qp(&mut qp, prob, lv);
        let info = guess.guess(k, &mut qp, &self.tags);
        let QpResult {
            outcome,
            iterations: iters,
        } = qp.solve(opts.max_iter, &mut self.y0);
        let mut status = match outcome {
            QpOutcome::Optimal => LevelStatus::Solved,
            QpOutcome::Capped => LevelStatus::Failed,
        };
        if status == LevelStatus::Solved
            && let Some(reference) = info.reference_objective
        {
            // The active-set answer must be at least as good as the
            // interior-point one (up to its tolerance).
            let obj = qp.objective();
            if obj > reference + tol.reference_objective * (1.0 + reference.abs()) {
                status = LevelStatus::Inaccurate;
            }
        }
        if status == LevelStatus::Failed {
            self.qp = Some(qp);
            return (status, iters + info.iterations);
        }
        guess.remember(k, &qp, &self.tags);
        // x ← x + N z.
        for (&zc, ncol) in qp.y[..pd].iter().zip(self.nb.chunks_exact(n)) {
            if zc != 0.0 {
                axpy(zc, ncol, &mut self.x[..n]);
            }
        }
        // Strongly active rows.
        self.units.clear();
        self.pinned.clear();
        let mthr = tol.multiplier * qp.grad_scale();
        for (w, &gi) in qp.working_set.iter().enumerate() {
            if qp.multipliers[w] <= mthr {
                continue;
            }
            match self.tags[gi] {
                Tag::BoxUpper(i) => {
                    self.x[i as usize] = self.hi[i as usize];
                    self.units.push(i as usize);
                }
                Tag::BoxLower(i) => {
                    self.x[i as usize] = self.lo[i as usize];
                    self.units.push(i as usize);
                }
                Tag::CarriedUpper(kk, r) | Tag::CarriedLower(kk, r) => self.pinned.push((kk, r)),
                Tag::OwnUpper(_) | Tag::OwnLower(_) => {}
            }
        }
        self.qp = Some(qp);
        (status, iters + info.iterations)
    }

    /// Fills the level QP (objective, own, box and carried rows, the
    /// feasible start) in null-space coordinates; `qp` is already sized.
    fn fill_level_qp(&mut self, qp: &mut QpWork, prob: &Problem, lv: Lv<'_>) {
        let n = prob.n;
        let pd = self.p;
        let nv = self.own.len();
        let ny = pd + nv;
        let nobj = self.obj.len();
        let mf = nobj + nv;
        let mi = qp.n_ineq_rows;
        let mut tmp = std::mem::take(&mut self.rn);
        let mut rowbuf = std::mem::take(&mut self.row);
        // Objective.
        let rows = lv.rows(n);
        if let Lv::User(l) = lv {
            let ax = &mut self.ax[..rows];
            ax.fill(0.0);
            if rows > 0 {
                for (acol, &xj) in l.a.as_slice().chunks_exact(rows).zip(&self.x[..n]) {
                    if xj != 0.0 {
                        axpy(xj, acol, ax);
                    }
                }
            }
        }
        {
            let fm = &mut qp.obj_matrix[..mf * ny];
            for (fcol, acol) in fm
                .chunks_exact_mut(mf)
                .zip(self.an.chunks_exact(rows.max(1)))
                .take(pd)
            {
                for (fo, &r) in fcol.iter_mut().zip(&self.obj) {
                    *fo = acol[r as usize];
                }
            }
            for (fo, &r) in qp.obj_target[..nobj].iter_mut().zip(&self.obj) {
                let r = r as usize;
                *fo = match lv {
                    Lv::User(l) => l.b[r] - self.ax[r],
                    Lv::Reg => self.xref[r] - self.x[r],
                };
            }
        }
        for jv in 0..nv {
            qp.set_f(nobj + jv, pd + jv, 1.0);
            qp.obj_target[nobj + jv] = 0.0;
        }
        // Inequality rows, feasible start y = (0, violation).
        self.tags.clear();
        let mut gi = 0;
        if let Some(iq) = lv.ineq() {
            let m = iq.c.nrows();
            for (jv, &r) in self.own.iter().enumerate() {
                let r = r as usize;
                for c in 0..pd {
                    tmp[c] = self.cn[c * m + r];
                }
                let cx = c_row_dot(iq, r, &self.x[..n]);
                qp.y[pd + jv] = dist(cx, iq.lower[r], iq.upper[r]);
                for (upper, bound) in [(true, iq.upper[r]), (false, iq.lower[r])] {
                    if !bound.is_finite() {
                        continue;
                    }
                    let sg = if upper { 1.0 } else { -1.0 };
                    for c in 0..pd {
                        qp.set_g(gi, c, sg * tmp[c]);
                    }
                    qp.set_g(gi, pd + jv, -sg);
                    qp.ineq_bound[gi] = sg * (bound - cx);
                    self.tags.push(if upper {
                        Tag::OwnUpper(r as u32)
                    } else {
                        Tag::OwnLower(r as u32)
                    });
                    gi += 1;
                }
            }
        }
        {
            // Box rows: ±row i of N.
            let (g, h) = (&mut qp.ineq_matrix[..mi * ny], &mut qp.ineq_bound[..mi]);
            let nb = &self.nb[..n * pd];
            for i in 0..n {
                if self.fixed[i] {
                    continue;
                }
                let xi = self.x[i];
                let (hi, lo) = (self.hi[i], self.lo[i]);
                let first = gi;
                if hi.is_finite() {
                    let row = &mut g[gi * ny..gi * ny + pd];
                    for (c, v) in row.iter_mut().enumerate() {
                        *v = nb[c * n + i];
                    }
                    h[gi] = hi - xi;
                    self.tags.push(Tag::BoxUpper(i as u32));
                    gi += 1;
                }
                if lo.is_finite() {
                    if gi > first {
                        let (a, b) = g.split_at_mut(gi * ny);
                        for (v, u) in b[..pd].iter_mut().zip(&a[first * ny..first * ny + pd]) {
                            *v = -u;
                        }
                    } else {
                        let row = &mut g[gi * ny..gi * ny + pd];
                        for (c, v) in row.iter_mut().enumerate() {
                            *v = -nb[c * n + i];
                        }
                    }
                    h[gi] = xi - lo;
                    self.tags.push(Tag::BoxLower(i as u32));
                    gi += 1;
                }
            }
        }
        for &(kk, r) in &self.carried {
            let Some(iq) = &prob.levels[kk as usize].ineq else {
                continue;
            };
            let ru = r as usize;
            let m = iq.c.nrows();
            let c = iq.c.as_slice();
            for (j, b) in rowbuf[..n].iter_mut().enumerate() {
                *b = c[j * m + ru];
            }
            self.project(n, &rowbuf[..n], &mut tmp[..pd]);
            let cx = c_row_dot(iq, ru, &self.x[..n]);
            for (upper, bound) in [(true, iq.upper[ru]), (false, iq.lower[ru])] {
                if !bound.is_finite() {
                    continue;
                }
                let sg = if upper { 1.0 } else { -1.0 };
                for c in 0..pd {
                    qp.set_g(gi, c, sg * tmp[c]);
                }
                qp.ineq_bound[gi] = sg * (bound - cx);
                self.tags.push(if upper {
                    Tag::CarriedUpper(kk, r)
                } else {
                    Tag::CarriedLower(kk, r)
                });
                gi += 1;
            }
        }
        self.rn = tmp;
        self.row = rowbuf;
    }

    /// Adds what level `k` fixed to the null space and the carried rows.
    /// `factored`: the level's rows are already factorised in `rt` (this
    /// many columns, full rank), by the free step.
    fn fix_rows(
        &mut self,
        prob: &Problem,
        k: usize,
        lv: Lv<'_>,
        factored: Option<usize>,
        rank_tol: f64,
        act_tol: f64,
    ) {
        let n = prob.n;
        let pd = self.p;
        // Rows of R (normalised, x-space), written straight as R N into rn (r × p).
        let mut rcount = 0;
        let lvl_rows = lv.rows(n);
        let iq = lv.ineq();
        let n_ineq = iq.map_or(0, |q| q.c.nrows());
        let total_rows = lvl_rows + n_ineq + self.units.len() + self.pinned.len();
        if pd == 0 {
            self.finish_carry(prob, k, act_tol);
            self.units.clear();
            return;
        }
        if let Some(rcount) = factored {
            self.update_basis(n, pd, rcount, rcount);
            self.finish_carry(prob, k, act_tol);
            return;
        }
        // Columns of (R N)ᵀ (p × rcount), rows of R normalised in x-space;
        // rows with nothing left in the null space are skipped.
        let mut rowbuf = std::mem::take(&mut self.row);
        let m_ineq = n_ineq;
        for idx in 0..total_rows {
            let col = &mut self.rt[rcount * pd..(rcount + 1) * pd];
            if idx < lvl_rows {
                let nx = self.anorm[idx];
                if nx == 0.0 {
                    continue;
                }
                let inv = 1.0 / nx;
                for (c, v) in col.iter_mut().enumerate() {
                    *v = self.an[c * lvl_rows + idx] * inv;
                }
            } else if idx < lvl_rows + n_ineq {
                let r = idx - lvl_rows;
                let Some(q) = iq else { continue };
                let cx = c_row_dot(q, r, &self.x[..n]);
                let viol = dist(cx, q.lower[r], q.upper[r]);
                let nx = self.cnorm[r];
                if nx == 0.0
                    || !(viol.abs() > act_tol * (1.0 + cx.abs()) || is_equality(q, r, act_tol))
                {
                    continue;
                }
                for c in 0..pd {
                    col[c] = self.cn[c * m_ineq + r] / nx;
                }
            } else if idx < lvl_rows + n_ineq + self.units.len() {
                let i = self.units[idx - lvl_rows - n_ineq];
                for c in 0..pd {
                    col[c] = self.nb[c * n + i];
                }
            } else {
                let (kk, r) = self.pinned[idx - lvl_rows - n_ineq - self.units.len()];
                let Some(q) = &prob.levels[kk as usize].ineq else {
                    continue;
                };
                for j in 0..n {
                    rowbuf[j] = q.c[(r as usize, j)];
                }
                let nx = rowbuf[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
                if nx == 0.0 {
                    continue;
                }
                for c in 0..pd {
                    col[c] = (0..n).map(|j| rowbuf[j] * self.nb[c * n + j]).sum::<f64>() / nx;
                }
            }
            let np = col.iter().map(|v| v * v).sum::<f64>().sqrt();
            if np > rank_tol {
                rcount += 1;
            }
        }
        self.row = rowbuf;
        // Its pivoted QR gives the null space of R N as the trailing
        // columns of Q.
        if rcount > 0 {
            let rank = qr_pivot(
                &mut self.rt[..pd * rcount],
                pd,
                rcount,
                &mut self.tau,
                &mut self.perm,
                &mut self.norms,
                rank_tol,
                1.0,
            );
            self.update_basis(n, pd, rcount, rank);
        }
        for &i in &self.units {
            self.fixed[i] = true;
        }
        let pinned = std::mem::take(&mut self.pinned);
        self.carried.retain(|kr| !pinned.contains(kr));
        self.pinned = pinned;
        self.finish_carry(prob, k, act_tol);
    }

    /// `N ← N · Q[:, rank..pd]` from the factorisation in `rt` (`rcount`
    /// columns of length `pd`).
    fn update_basis(&mut self, n: usize, pd: usize, rcount: usize, rank: usize) {
        {
            let mut np = 0;
            for c in rank..pd {
                self.col[..pd].fill(0.0);
                self.col[c] = 1.0;
                apply_q(
                    &self.rt[..pd * rcount],
                    pd,
                    rank,
                    &self.tau,
                    &mut self.col[..pd],
                );
                // New basis column: N · (Q e_c).
                let out = &mut self.nb2[np * n..(np + 1) * n];
                out.fill(0.0);
                for (ncol, &w) in self.nb.chunks_exact(n).zip(&self.col[..pd]) {
                    if w != 0.0 {
                        axpy(w, ncol, out);
                    }
                }
                np += 1;
            }
            std::mem::swap(&mut self.nb, &mut self.nb2);
            self.p = np;
        }
    }

    /// Carries level `k`'s satisfied, non-equality inequality rows down.
    fn finish_carry(&mut self, prob: &Problem, k: usize, act_tol: f64) {
        let n = prob.n;
        let Some(q) = &prob.levels[k].ineq else {
            return;
        };
        let m = q.c.nrows();
        let c = q.c.as_slice();
        for r in 0..m {
            let cx = c_row_dot(q, r, &self.x[..n]);
            let viol = dist(cx, q.lower[r], q.upper[r]);
            if viol.abs() > act_tol * (1.0 + cx.abs()) || is_equality(q, r, act_tol) {
                continue;
            }
            // A row on one variable tightens the box instead (the
            // intersection holds x, so it is not empty).
            let mut single = None;
            for j in 0..n {
                if c[j * m + r] != 0.0 {
                    single = if single.is_none() { Some(j) } else { None };
                    if single.is_none() {
                        break;
                    }
                }
            }
            match single {
                Some(j) if !self.fixed[j] => {
                    let a = c[j * m + r];
                    let (l, u) = if a > 0.0 {
                        (q.lower[r] / a, q.upper[r] / a)
                    } else {
                        (q.upper[r] / a, q.lower[r] / a)
                    };
                    self.lo[j] = self.lo[j].max(l.min(self.x[j]));
                    self.hi[j] = self.hi[j].min(u.max(self.x[j]));
                }
                _ => self.carried.push((k as u32, r as u32)),
            }
        }
    }
}

/// `sqrt(‖A x − b‖² + ‖violation‖²)` without allocation.
pub(crate) fn residual(level: &Level, x: &[f64]) -> f64 {
    let n = x.len();
    let rows = level.a.nrows();
    let a = level.a.as_slice();
    let mut s = 0.0;
    for (r, b) in level.b.iter().enumerate() {
        let ax: f64 = x[..n]
            .iter()
            .enumerate()
            .map(|(j, xj)| a[j * rows + r] * xj)
            .sum();
        s += (ax - b).powi(2);
    }
    if let Some(iq) = &level.ineq {
        for r in 0..iq.c.nrows() {
            s += dist(c_row_dot(iq, r, x), iq.lower[r], iq.upper[r]).powi(2);
        }
    }
    s.sqrt()
}

/// Pushes the indices of `x` within `tol·(1+|bound|)` of a finite bound.
pub(crate) fn push_active(p: &Problem, x: &[f64], tol: f64, out: &mut Vec<usize>) {
    let near = |x: f64, b: f64| b.is_finite() && (x - b).abs() <= tol * (1.0 + b.abs());
    let bounds = p.lower.as_slice().iter().zip(p.upper.as_slice());
    for (i, (&xi, (&l, &u))) in x.iter().zip(bounds).enumerate() {
        if near(xi, l) || near(xi, u) {
            out.push(i);
        }
    }
}

/// `out (rows × p) = A (rows × n, column-major) · N (n × p)`.
fn times_n(a: &[f64], rows: usize, n: usize, nb: &[f64], p: usize, out: &mut [f64]) {
    if rows == 0 {
        return;
    }
    for (o, ncol) in out[..rows * p]
        .chunks_exact_mut(rows)
        .zip(nb.chunks_exact(n))
    {
        o.fill(0.0);
        for (acol, &v) in a[..rows * n].chunks_exact(rows).zip(ncol) {
            if v != 0.0 {
                axpy(v, acol, o);
            }
        }
    }
}

/// Euclidean norms of the rows of `a` (rows × n, column-major).
fn row_norms(a: &[f64], rows: usize, n: usize, out: &mut [f64]) {
    let out = &mut out[..rows];
    out.fill(0.0);
    if rows == 0 {
        return;
    }
    for col in a[..rows * n].chunks_exact(rows) {
        for (o, v) in out.iter_mut().zip(col) {
            *o += v * v;
        }
    }
    for v in out {
        *v = v.sqrt();
    }
}
