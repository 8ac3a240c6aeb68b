//! Stage 3: the level QP in null-space coordinates.
//!
//! # Method
//!
//! With `x = x₀ + N z` and `v` the slacks of the level's own inequality
//! rows that still move, the level is `min ½‖F y − f‖²`, `G y ≤ h` over
//! `y = (z, v)`:
//!
//! * `F = [A_T N, 0; 0, I]`, `f = (b_T − A_T x₀, 0)` for the moving task
//!   rows `T` (for the regularising level `A = I`, `b = x_ref`);
//! * `G` holds, in this order, both sides of each own row
//!   (`±(C_r N z − v_r) ≤ ±(bound − C_r x₀)`), both sides of the box on the
//!   variables that are not fixed (`±N_i z ≤ …`), and both sides of each
//!   carried row (`±C_r N z ≤ …`), each finite side once; [`super::Tag`]
//!   says which is which;
//! * the feasible start is `z = 0`, `v` = the own rows' violation.
//!
//! The active-set kernel solves it from the [`super::Guess`]'s working
//! set; with an interior-point reference objective, an answer worse by
//! more than [`crate::Tolerances::reference_objective`] is inaccurate.
//! Then `x ← x₀ + N z`, and every working bound or carried row with a
//! multiplier above [`crate::Tolerances::multiplier`] (relative to the
//! gradient scale) is strongly active: its variable is set onto the bound
//! and it is fixed by the null-space update.

use super::{Guess, Hierarchy, LevelData, LevelOutcome, Tag, c_row_dot, dist};
use crate::active_set::{QpOutcome, QpResult, QpWork, axpy};
use crate::{LevelStatus, Options, Problem};

impl Hierarchy {
    /// Number of finite sides of the own, box and carried rows: the rows
    /// of the level QP's `G`.
    fn count_ineq_rows(&self, prob: &Problem, lv: LevelData<'_>) -> usize {
        let n = prob.n;
        let mut mi = 0;
        if let Some(iq) = lv.ineq() {
            for &r in &self.own_rows {
                mi += usize::from(iq.upper[r as usize].is_finite())
                    + usize::from(iq.lower[r as usize].is_finite());
            }
        }
        for i in 0..n {
            if !self.fixed[i] {
                mi += usize::from(self.box_upper[i].is_finite())
                    + usize::from(self.box_lower[i].is_finite());
            }
        }
        for rr in &self.carried {
            if let Some(iq) = &prob.levels[rr.level as usize].ineq {
                let r = rr.row as usize;
                mi += usize::from(iq.upper[r].is_finite()) + usize::from(iq.lower[r].is_finite());
            }
        }
        mi
    }

    /// Builds and solves the level QP of level `k`, moves `x` to its
    /// answer and records the strongly active bounds and carried rows in
    /// `pinned_vars` and `pinned_rows`.
    pub(super) fn solve_level_qp<G: Guess>(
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
        let nv = self.own_rows.len();
        let ny = pd + nv;
        let mf = self.task_rows.len() + nv;
        let mi = self.count_ineq_rows(prob, lv);
        let mut qp = self.level_qp.take().unwrap_or_default();
        qp.reset(ny, mf, mi);
        qp.tol = tol;
        self.fill_level_qp(&mut qp, prob, lv);
        let info = guess.guess(k, &mut qp, &self.g_tags);
        let QpResult {
            outcome,
            iterations,
        } = qp.solve(opts.max_iter, &mut self.qp_scratch);
        let iterations = iterations + info.iterations;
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
            self.level_qp = Some(qp);
            return LevelOutcome::new(status, iterations);
        }
        guess.remember(k, &qp, &self.g_tags);
        // x ← x + N z.
        for (&zc, ncol) in qp.y[..pd].iter().zip(self.null_basis.chunks_exact(n)) {
            if zc != 0.0 {
                axpy(zc, ncol, &mut self.x[..n]);
            }
        }
        self.read_strongly_active(&qp, tol.multiplier);
        self.level_qp = Some(qp);
        LevelOutcome::new(status, iterations)
    }

    /// Strongly active rows of the solved level QP: bounds (their variable
    /// set onto the bound) into `pinned_vars`, carried rows into
    /// `pinned_rows`.
    fn read_strongly_active(&mut self, qp: &QpWork, multiplier_tol: f64) {
        self.pinned_vars.clear();
        self.pinned_rows.clear();
        let mthr = multiplier_tol * qp.grad_scale();
        for (w, &gi) in qp.working_set.iter().enumerate() {
            if qp.multipliers[w] <= mthr {
                continue;
            }
            match self.g_tags[gi] {
                Tag::BoxUpper(i) => {
                    self.x[i as usize] = self.box_upper[i as usize];
                    self.pinned_vars.push(i as usize);
                }
                Tag::BoxLower(i) => {
                    self.x[i as usize] = self.box_lower[i as usize];
                    self.pinned_vars.push(i as usize);
                }
                Tag::CarriedUpper(rr) | Tag::CarriedLower(rr) => self.pinned_rows.push(rr),
                Tag::OwnUpper(_) | Tag::OwnLower(_) => {}
            }
        }
    }

    /// Fills the level QP (objective, own, box and carried rows, the
    /// feasible start) in null-space coordinates; `qp` is already sized.
    fn fill_level_qp(&mut self, qp: &mut QpWork, prob: &Problem, lv: LevelData<'_>) {
        let n = prob.n;
        let pd = self.null_dim;
        let nv = self.own_rows.len();
        let ny = pd + nv;
        let nobj = self.task_rows.len();
        let mf = nobj + nv;
        let mi = qp.n_ineq_rows;
        let mut tmp = std::mem::take(&mut self.projected_row);
        let mut rowbuf = std::mem::take(&mut self.x_row);
        // Objective.
        let rows = lv.rows(n);
        if let LevelData::User(l) = lv {
            let ax = &mut self.a_x[..rows];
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
                .zip(self.a_null.chunks_exact(rows.max(1)))
                .take(pd)
            {
                for (fo, &r) in fcol.iter_mut().zip(&self.task_rows) {
                    *fo = acol[r as usize];
                }
            }
            for (fo, &r) in qp.obj_target[..nobj].iter_mut().zip(&self.task_rows) {
                let r = r as usize;
                *fo = match lv {
                    LevelData::User(l) => l.b[r] - self.a_x[r],
                    LevelData::Regularizing => self.x_ref[r] - self.x[r],
                };
            }
        }
        for jv in 0..nv {
            qp.set_f(nobj + jv, pd + jv, 1.0);
            qp.obj_target[nobj + jv] = 0.0;
        }
        // Inequality rows, feasible start y = (0, violation).
        self.g_tags.clear();
        let mut gi = 0;
        if let Some(iq) = lv.ineq() {
            let m = iq.c.nrows();
            for (jv, &r) in self.own_rows.iter().enumerate() {
                let r = r as usize;
                for c in 0..pd {
                    tmp[c] = self.c_null[c * m + r];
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
                    self.g_tags.push(if upper {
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
            let nb = &self.null_basis[..n * pd];
            for i in 0..n {
                if self.fixed[i] {
                    continue;
                }
                let xi = self.x[i];
                let (hi, lo) = (self.box_upper[i], self.box_lower[i]);
                let first = gi;
                if hi.is_finite() {
                    let row = &mut g[gi * ny..gi * ny + pd];
                    for (c, v) in row.iter_mut().enumerate() {
                        *v = nb[c * n + i];
                    }
                    h[gi] = hi - xi;
                    self.g_tags.push(Tag::BoxUpper(i as u32));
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
                    self.g_tags.push(Tag::BoxLower(i as u32));
                    gi += 1;
                }
            }
        }
        for &rr in &self.carried {
            let Some(iq) = &prob.levels[rr.level as usize].ineq else {
                continue;
            };
            let ru = rr.row as usize;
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
                self.g_tags.push(if upper {
                    Tag::CarriedUpper(rr)
                } else {
                    Tag::CarriedLower(rr)
                });
                gi += 1;
            }
        }
        self.projected_row = tmp;
        self.x_row = rowbuf;
    }
}
