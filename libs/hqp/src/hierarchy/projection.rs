//! Stage 1: the level's rows in null-space coordinates.
//!
//! # Method
//!
//! `A N` and `C N` are formed once per level and reused by the shortcuts,
//! the level QP and the null-space update. A task row moves when
//! `‖A_r N‖ > rank · ‖A_r‖`; an inequality row moves when, in addition, it
//! has a finite side. Rows that do not move are constant on the null space
//! and cannot change the level's optimum: they are left out of the QP
//! (all-zero rows among them).

use super::{Hierarchy, LevelData};
use crate::active_set::{axpy, dot};

impl Hierarchy {
    /// `out_c = Σ_j row_j N[j, c]` for c < p.
    pub(super) fn project(&self, n: usize, row: &[f64], out: &mut [f64]) {
        for (o, ncol) in out
            .iter_mut()
            .zip(self.null_basis.chunks_exact(n))
            .take(self.null_dim)
        {
            *o = dot(&row[..n], ncol);
        }
    }

    /// Forms `A N`, `C N` and the row norms of level `lv`, and selects the
    /// task rows (`task_rows`) and own inequality rows (`own_rows`) that
    /// still move, by the relative cut `rank_tol`.
    pub(super) fn project_level(&mut self, lv: LevelData<'_>, n: usize, rank_tol: f64) {
        let pd = self.null_dim;
        let rows = lv.rows(n);
        match lv {
            LevelData::User(l) => {
                times_n(
                    l.a.as_slice(),
                    rows,
                    n,
                    &self.null_basis,
                    pd,
                    &mut self.a_null,
                );
                row_norms(l.a.as_slice(), rows, n, &mut self.a_row_norms);
            }
            LevelData::Regularizing => {
                self.a_null[..n * pd].copy_from_slice(&self.null_basis[..n * pd]);
                self.a_row_norms[..n].fill(1.0);
            }
        }
        if let Some(iq) = lv.ineq() {
            let m = iq.c.nrows();
            times_n(
                iq.c.as_slice(),
                m,
                n,
                &self.null_basis,
                pd,
                &mut self.c_null,
            );
            row_norms(iq.c.as_slice(), m, n, &mut self.c_row_norms);
        }
        // Task rows that still move.
        self.task_rows.clear();
        if rows > 0 {
            let np2 = &mut self.a_null_norms_sq[..rows];
            np2.fill(0.0);
            for col in self.a_null[..rows * pd].chunks_exact(rows) {
                for (o, v) in np2.iter_mut().zip(col) {
                    *o += v * v;
                }
            }
            for r in 0..rows {
                let nx = self.a_row_norms[r];
                if nx > 0.0 && np2[r].sqrt() > rank_tol * nx {
                    self.task_rows.push(r as u32);
                }
            }
        }
        // Own inequality rows that still move and have a finite side.
        self.own_rows.clear();
        if let Some(iq) = lv.ineq() {
            let m = iq.c.nrows();
            for r in 0..m {
                let nx = self.c_row_norms[r];
                if nx == 0.0 || !(iq.lower[r].is_finite() || iq.upper[r].is_finite()) {
                    continue;
                }
                let np = (0..pd)
                    .map(|c| self.c_null[c * m + r].powi(2))
                    .sum::<f64>()
                    .sqrt();
                if np > rank_tol * nx {
                    self.own_rows.push(r as u32);
                }
            }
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
