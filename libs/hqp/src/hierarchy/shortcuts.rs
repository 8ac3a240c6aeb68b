//! Stage 2: exact shortcuts that replace the level QP when they apply.
//!
//! # Method
//!
//! An inequality-only level whose rows all hold (none an equality) has its
//! optimum, zero, at the current `x`; where some rows are violated, the
//! minimum-norm step in the null space that puts each on the bound it
//! breaks reaches that optimum when it keeps every other row, the box and
//! the carried rows ([`Hierarchy::settle_ineq_level`]; the step only with
//! [`super::Guess::shortcuts`], the native backend).
//!
//! A task level without inequality rows that ended free in the last cycle
//! ([`super::Guess::expects_free`]) is first solved unconstrained
//! ([`Hierarchy::try_free_step`]): when its rows, normalised and
//! projected, have full rank, `A x = b` has an exact minimum-norm solution
//! in the null space, found through the same pivoted QR the null-space
//! update needs (left in `rows_qr`); if it keeps the box and the carried
//! rows it is the level's optimum, else the level QP runs.
//!
//! Both solve `Mᵀ z = d` for the columns `M` in `rows_qr` by
//! [`Hierarchy::exact_step`].

use super::{Hierarchy, LevelData, c_row_dot, dist, is_equality};
use crate::active_set::{axpy, dot};
use crate::qr::{apply_q, qr_pivot, solve_upper_t};
use crate::{Inequality, Level, Problem};

impl Hierarchy {
    /// Tries the level's unconstrained optimum: with its rows (normalised,
    /// projected) of full rank, `A x = b` has an exact minimum-norm solution
    /// in the null space; when that keeps the box and the carried rows, it
    /// is the level's optimum with no active row, and `x` moves. The
    /// factorisation left in `rows_qr` is the one the null-space update
    /// needs.
    pub(super) fn try_free_step(&mut self, prob: &Problem, l: &Level, rank_tol: f64) -> bool {
        let n = prob.n;
        let pd = self.null_dim;
        let rows = l.a.nrows();
        let a = l.a.as_slice();
        // Columns of (D A N)ᵀ, as the null-space update builds them, and
        // the targets D (b − A x).
        for (q, &r) in self.task_rows.iter().enumerate() {
            let r = r as usize;
            let inv = 1.0 / self.a_row_norms[r];
            for (c, v) in self.rows_qr[q * pd..(q + 1) * pd].iter_mut().enumerate() {
                *v = self.a_null[c * rows + r] * inv;
            }
            let ax: f64 = self.x[..n]
                .iter()
                .enumerate()
                .map(|(j, xj)| a[j * rows + r] * xj)
                .sum();
            self.step_targets[q] = (l.b[r] - ax) * inv;
        }
        if !self.exact_step(prob, self.task_rows.len(), rank_tol) {
            return false;
        }
        self.x[..n].copy_from_slice(&self.x_candidate[..n]);
        true
    }

    /// An inequality-only level: true when its optimum (no slack, every
    /// multiplier zero) is at `x`, as it is, or, with `step`, after the
    /// minimum-norm step in the null space that puts each violated row on
    /// the bound it breaks, when that keeps every row of the level, the box
    /// and the carried rows (`x` then moves). False with an equality row.
    pub(super) fn settle_ineq_level(
        &mut self,
        prob: &Problem,
        iq: &Inequality,
        step: bool,
        rank_tol: f64,
        act_tol: f64,
    ) -> bool {
        let n = prob.n;
        let pd = self.null_dim;
        let m = iq.c.nrows();
        if (0..m).any(|r| is_equality(iq, r, act_tol)) {
            return false;
        }
        let c = iq.c.as_slice();
        // Violated rows, normalised and projected, as columns of rows_qr,
        // with their normalised distances to the bound they break.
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
                self.x_row[j] = c[j * m + r] / nx;
            }
            let col = &mut self.rows_qr[k * pd..(k + 1) * pd];
            for (v, ncol) in col.iter_mut().zip(self.null_basis.chunks_exact(n)) {
                *v = dot(&self.x_row[..n], ncol);
            }
            self.step_targets[k] = -d / nx;
            k += 1;
        }
        if k == 0 {
            return true;
        }
        if !self.exact_step(prob, k, rank_tol) {
            return false;
        }
        let xn = &self.x_candidate[..n];
        for r in 0..m {
            let cx = c_row_dot(iq, r, xn);
            if dist(cx, iq.lower[r], iq.upper[r]).abs() > act_tol * (1.0 + cx.abs()) {
                return false;
            }
        }
        self.x[..n].copy_from_slice(&self.x_candidate[..n]);
        true
    }

    /// The minimum-norm step `z` in the null space with `Mᵀ z = d` for the
    /// `k` columns of `M` in `rows_qr` (normalised rows, projected) and
    /// their targets `d` in `step_targets` (column order), by a pivoted QR
    /// of `M` left in `rows_qr`. When the columns have full rank and
    /// `x + N z` keeps the box and the carried rows, leaves `x + N z` in
    /// `x_candidate` and returns true.
    fn exact_step(&mut self, prob: &Problem, k: usize, rank_tol: f64) -> bool {
        let n = prob.n;
        let pd = self.null_dim;
        if k == 0 || k > pd {
            return false;
        }
        let rank = qr_pivot(
            &mut self.rows_qr[..pd * k],
            pd,
            k,
            &mut self.qr_tau,
            &mut self.qr_perm,
            &mut self.qr_col_norms,
            rank_tol,
            1.0,
        );
        if rank < k {
            return false;
        }
        // M P = Q R: Rᵀ w = Pᵀ d, z = Q [w; 0].
        let z = &mut self.null_step[..pd];
        z.fill(0.0);
        for (q, v) in z.iter_mut().enumerate().take(k) {
            *v = self.step_targets[self.qr_perm[q]];
        }
        solve_upper_t(&self.rows_qr[..pd * k], pd, k, z);
        apply_q(&self.rows_qr[..pd * k], pd, k, &self.qr_tau, z);
        let xn = &mut self.x_candidate[..n];
        xn.copy_from_slice(&self.x[..n]);
        for (&zc, ncol) in z.iter().zip(self.null_basis.chunks_exact(n)) {
            if zc != 0.0 {
                axpy(zc, ncol, xn);
            }
        }
        for i in 0..n {
            let inside = xn[i] >= self.box_lower[i] && xn[i] <= self.box_upper[i];
            if !self.fixed[i] && !inside {
                return false;
            }
        }
        self.carried.iter().all(|&rr| {
            prob.levels[rr.level as usize]
                .ineq
                .as_ref()
                .is_none_or(|q| {
                    let r = rr.row as usize;
                    dist(c_row_dot(q, r, xn), q.lower[r], q.upper[r]) == 0.0
                })
        })
    }

    /// True when `x` satisfies every own inequality row that still moves.
    pub(super) fn own_rows_hold(&self, lv: LevelData<'_>, n: usize) -> bool {
        let Some(iq) = lv.ineq() else {
            return true;
        };
        self.own_rows.iter().all(|&r| {
            let r = r as usize;
            dist(c_row_dot(iq, r, &self.x[..n]), iq.lower[r], iq.upper[r]) == 0.0
        })
    }
}
