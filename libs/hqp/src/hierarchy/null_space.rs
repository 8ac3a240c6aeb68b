//! Stage 4: the null-space update and the rows carried down.
//!
//! # Method
//!
//! After a level, the rows it fixed are stacked as `R` (each normalised to
//! unit length in x-space): its task rows, its own inequality rows that are
//! violated or equalities, the unit rows of the bounds it made strongly
//! active and the carried rows it made strongly active. Their projections
//! `(R N)ᵀ` (p × r, rows with nothing left in the null space skipped) are
//! factorised by a pivoted Householder QR with the cut
//! [`crate::Tolerances::rank`]; the trailing columns of `Q` span
//! `null(R N)`, and `N ← N · Q[:, rank..]`. Dependent, duplicate and
//! conflicting rows fall below the cut and cost nothing. When the free step
//! already factorised the level's rows, that factorisation is reused.
//!
//! The level's own inequality rows that hold and are not equalities are
//! carried down as hard rows of every lower level; a row on one variable
//! tightens that variable's box instead (the intersection holds `x`, so it
//! is never empty).

use super::{Hierarchy, LevelData, RowRef, c_row_dot, dist, is_equality};
use crate::Problem;
use crate::active_set::axpy;
use crate::qr::{apply_q, qr_pivot};

impl Hierarchy {
    /// Adds what level `k` fixed to the null space and the carried rows.
    /// `factored`: the level's rows are already factorised in `rows_qr` (this
    /// many columns, full rank), by the free step.
    pub(super) fn fix_rows(
        &mut self,
        prob: &Problem,
        k: usize,
        lv: LevelData<'_>,
        factored: Option<usize>,
        rank_tol: f64,
        act_tol: f64,
    ) {
        let n = prob.n;
        let pd = self.null_dim;
        // Rows of R (normalised, x-space), written straight as R N into rows_qr (p × r).
        let mut rcount = 0;
        let lvl_rows = lv.rows(n);
        let iq = lv.ineq();
        let n_ineq = iq.map_or(0, |q| q.c.nrows());
        let total_rows = lvl_rows + n_ineq + self.pinned_vars.len() + self.pinned_rows.len();
        if pd == 0 {
            self.finish_carry(prob, k, act_tol);
            self.pinned_vars.clear();
            return;
        }
        if let Some(rcount) = factored {
            self.update_basis(n, pd, rcount, rcount);
            self.finish_carry(prob, k, act_tol);
            return;
        }
        // Columns of (R N)ᵀ (p × rcount), rows of R normalised in x-space;
        // rows with nothing left in the null space are skipped.
        let mut rowbuf = std::mem::take(&mut self.x_row);
        let m_ineq = n_ineq;
        for idx in 0..total_rows {
            let col = &mut self.rows_qr[rcount * pd..(rcount + 1) * pd];
            if idx < lvl_rows {
                let nx = self.a_row_norms[idx];
                if nx == 0.0 {
                    continue;
                }
                let inv = 1.0 / nx;
                for (c, v) in col.iter_mut().enumerate() {
                    *v = self.a_null[c * lvl_rows + idx] * inv;
                }
            } else if idx < lvl_rows + n_ineq {
                let r = idx - lvl_rows;
                let Some(q) = iq else { continue };
                let cx = c_row_dot(q, r, &self.x[..n]);
                let viol = dist(cx, q.lower[r], q.upper[r]);
                let nx = self.c_row_norms[r];
                if nx == 0.0
                    || !(viol.abs() > act_tol * (1.0 + cx.abs()) || is_equality(q, r, act_tol))
                {
                    continue;
                }
                for c in 0..pd {
                    col[c] = self.c_null[c * m_ineq + r] / nx;
                }
            } else if idx < lvl_rows + n_ineq + self.pinned_vars.len() {
                let i = self.pinned_vars[idx - lvl_rows - n_ineq];
                for c in 0..pd {
                    col[c] = self.null_basis[c * n + i];
                }
            } else {
                let rr = self.pinned_rows[idx - lvl_rows - n_ineq - self.pinned_vars.len()];
                let Some(q) = &prob.levels[rr.level as usize].ineq else {
                    continue;
                };
                for j in 0..n {
                    rowbuf[j] = q.c[(rr.row as usize, j)];
                }
                let nx = rowbuf[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
                if nx == 0.0 {
                    continue;
                }
                for c in 0..pd {
                    col[c] = (0..n)
                        .map(|j| rowbuf[j] * self.null_basis[c * n + j])
                        .sum::<f64>()
                        / nx;
                }
            }
            let np = col.iter().map(|v| v * v).sum::<f64>().sqrt();
            if np > rank_tol {
                rcount += 1;
            }
        }
        self.x_row = rowbuf;
        // Its pivoted QR gives the null space of R N as the trailing
        // columns of Q.
        if rcount > 0 {
            let rank = qr_pivot(
                &mut self.rows_qr[..pd * rcount],
                pd,
                rcount,
                &mut self.qr_tau,
                &mut self.qr_perm,
                &mut self.qr_col_norms,
                rank_tol,
                1.0,
            );
            self.update_basis(n, pd, rcount, rank);
        }
        for &i in &self.pinned_vars {
            self.fixed[i] = true;
        }
        let pinned = std::mem::take(&mut self.pinned_rows);
        self.carried.retain(|kr| !pinned.contains(kr));
        self.pinned_rows = pinned;
        self.finish_carry(prob, k, act_tol);
    }

    /// `N ← N · Q[:, rank..pd]` from the factorisation in `rows_qr` (`rcount`
    /// columns of length `pd`).
    fn update_basis(&mut self, n: usize, pd: usize, rcount: usize, rank: usize) {
        {
            let mut np = 0;
            for c in rank..pd {
                self.basis_coeffs[..pd].fill(0.0);
                self.basis_coeffs[c] = 1.0;
                apply_q(
                    &self.rows_qr[..pd * rcount],
                    pd,
                    rank,
                    &self.qr_tau,
                    &mut self.basis_coeffs[..pd],
                );
                // New basis column: N · (Q e_c).
                let out = &mut self.next_basis[np * n..(np + 1) * n];
                out.fill(0.0);
                for (ncol, &w) in self
                    .null_basis
                    .chunks_exact(n)
                    .zip(&self.basis_coeffs[..pd])
                {
                    if w != 0.0 {
                        axpy(w, ncol, out);
                    }
                }
                np += 1;
            }
            std::mem::swap(&mut self.null_basis, &mut self.next_basis);
            self.null_dim = np;
        }
    }

    /// Carries level `k`'s satisfied, non-equality inequality rows down.
    pub(super) fn finish_carry(&mut self, prob: &Problem, k: usize, act_tol: f64) {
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
                    self.box_lower[j] = self.box_lower[j].max(l.min(self.x[j]));
                    self.box_upper[j] = self.box_upper[j].min(u.max(self.x[j]));
                }
                _ => self.carried.push(RowRef {
                    level: k as u32,
                    row: r as u32,
                }),
            }
        }
    }
}
