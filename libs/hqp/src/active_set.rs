//! Dense primal active-set solver for one level:
//! `min ½‖F y − f‖²` subject to `G y ≤ h`, from a feasible start.
//!
//! Every iteration solves the equality-constrained least squares on the
//! working set through the null space of the working rows (Householder QR
//! of the normalised working rows with column pivoting, rank cut
//! [`QpWork::rank_tol`]), takes a step to the face minimiser (pivoted QR
//! least squares, basic solution), and either stops at a blocking row (added) or
//! checks the multipliers (the most negative one is dropped). The working
//! rows stay linearly independent: a blocking row always has a component
//! in the current null space. After [`BLAND_AFTER`] iterations the choices
//! switch to the smallest index (Bland's rule) so degenerate vertices
//! cannot cycle; a hard cap ends the solve as failed.
//!
//! All buffers live in [`QpWork`] and only grow; a solve of a size seen
//! before does not allocate.

// Dense kernels index several buffers with one loop variable.
#![allow(clippy::needless_range_loop)]

use crate::qr::{apply_q, apply_qt, qr_pivot, solve_upper, solve_upper_t};

/// Iterations after which ties are broken by the smallest index.
pub(crate) const BLAND_AFTER: u32 = 24;

/// Problem data, state and scratch of the level solver (column-major).
#[derive(Debug, Default, Clone)]
pub(crate) struct QpWork {
    /// Number of unknowns.
    pub ny: usize,
    /// Objective rows.
    pub mf: usize,
    /// Inequality rows.
    pub mi: usize,
    /// `F` (mf × ny, leading dimension mf).
    pub fm: Vec<f64>,
    /// `f` (mf).
    pub f: Vec<f64>,
    /// `G` (mi × ny, row-major: row `i` is `g[i·ny..(i+1)·ny]`).
    pub g: Vec<f64>,
    /// `h` (mi).
    pub h: Vec<f64>,
    /// Current iterate; holds the feasible start on entry.
    pub y: Vec<f64>,
    /// Working set (row indices of `G`).
    pub work: Vec<usize>,
    /// Multiplier of each working row, valid after a successful solve.
    pub mu: Vec<f64>,
    /// Relative rank cut.
    pub rank_tol: f64,
    in_work: Vec<bool>,
    row_norm: Vec<f64>,
    slack: Vec<f64>,
    gp: Vec<f64>,
    mscale: f64,
    fnorm: f64,
    /// Z is a selection of coordinates (`zsel`): every working row has one
    /// non-zero, in `wcol` (the identity when there are no working rows).
    z_sel: bool,
    zsel: Vec<usize>,
    wcol: Vec<usize>,
    col_used: Vec<bool>,
    gw: Vec<f64>,
    fz: Vec<f64>,
    r: Vec<f64>,
    p: Vec<f64>,
    t: Vec<f64>,
    s: Vec<f64>,
    tau: Vec<f64>,
    tau2: Vec<f64>,
    perm: Vec<usize>,
    perm2: Vec<usize>,
    norms: Vec<f64>,
    nz: usize,
    rank: usize,
}

/// Result of a level solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum QpOutcome {
    /// KKT conditions hold.
    Optimal,
    /// Iteration cap reached.
    Capped,
}

fn grow(v: &mut Vec<f64>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

impl QpWork {
    /// Makes every buffer large enough for problems up to these sizes.
    pub fn reserve(&mut self, ny: usize, mf: usize, mi: usize) {
        grow(&mut self.fm, mf * ny);
        grow(&mut self.f, mf);
        grow(&mut self.g, mi * ny);
        grow(&mut self.h, mi);
        grow(&mut self.y, ny);
        grow(&mut self.mu, ny.max(1));
        grow(&mut self.row_norm, mi);
        grow(&mut self.slack, mi);
        grow(&mut self.gp, mi);
        grow(&mut self.gw, ny * ny);
        grow(&mut self.fz, mf * ny);
        grow(&mut self.r, mf.max(ny));
        grow(&mut self.p, ny);
        grow(&mut self.t, mi.max(ny).max(mf));
        grow(&mut self.s, ny);
        grow(&mut self.tau, ny);
        grow(&mut self.tau2, ny);
        grow(&mut self.norms, ny.max(1));
        grow(&mut self.r, mf.max(ny));
        if self.perm.len() < ny {
            self.perm.resize(ny, 0);
            self.perm2.resize(ny, 0);
        }
        for v in [&mut self.zsel, &mut self.wcol] {
            if v.len() < ny {
                v.resize(ny, 0);
            }
        }
        if self.col_used.len() < ny {
            self.col_used.resize(ny, false);
        }
        if self.in_work.len() < mi {
            self.in_work.resize(mi, false);
        }
        self.work.clear();
        if self.work.capacity() < ny {
            self.work.reserve(ny);
        }
    }

    /// Sets the sizes and clears the data (allocates only when a size
    /// exceeds what [`Self::reserve`] prepared).
    pub fn reset(&mut self, ny: usize, mf: usize, mi: usize) {
        self.reserve(ny, mf, mi);
        self.ny = ny;
        self.mf = mf;
        self.mi = mi;
        self.fm[..mf * ny].fill(0.0);
        self.g[..mi * ny].fill(0.0);
        self.y[..ny].fill(0.0);
    }

    /// `F[i, j]`.
    pub fn set_f(&mut self, i: usize, j: usize, v: f64) {
        self.fm[j * self.mf + i] = v;
    }

    /// `G[i, j]`.
    pub fn set_g(&mut self, i: usize, j: usize, v: f64) {
        self.g[i * self.ny + j] = v;
    }

    /// Row `i` of `G`.
    fn g_row(&self, i: usize) -> &[f64] {
        &self.g[i * self.ny..(i + 1) * self.ny]
    }

    fn g_row_dot(&self, i: usize, x: &[f64]) -> f64 {
        dot(self.g_row(i), &x[..self.ny])
    }

    /// `½‖F y − f‖²` at the current iterate.
    pub fn objective(&self) -> f64 {
        let (ny, mf) = (self.ny, self.mf);
        let mut s = 0.0;
        for i in 0..mf {
            let fy: f64 = (0..ny).map(|j| self.fm[j * mf + i] * self.y[j]).sum();
            s += (fy - self.f[i]).powi(2);
        }
        0.5 * s
    }

    /// Scale of the gradient, for relative multiplier tolerances (computed
    /// by [`Self::solve`]; `F` and `f` do not change during a solve).
    pub fn grad_scale(&self) -> f64 {
        self.mscale
    }

    /// The gradient scale, and `‖F‖_F` into `fnorm`.
    fn compute_grad_scale(&mut self) -> f64 {
        let (ny, mf) = (self.ny, self.mf);
        let mut fnorm2 = 0.0;
        let mut ftf = 0.0_f64;
        if mf > 0 {
            let f = &self.f[..mf];
            for col in self.fm[..mf * ny].chunks_exact(mf) {
                fnorm2 += dot(col, col);
                ftf = ftf.max(dot(col, f).abs());
            }
        }
        self.fnorm = fnorm2.sqrt();
        1.0 + ftf + fnorm2
    }

    /// `slack_i = max(0, h_i − G_i y)` for every row.
    fn refresh_slack(&mut self) {
        for i in 0..self.mi {
            self.slack[i] = (self.h[i] - self.g_row_dot(i, &self.y[..self.ny])).max(0.0);
        }
    }

    /// Pivoted QR of the normalised working rows (`G̃_Wᵀ = Q R`, ny × w) in
    /// `gw`: the null-space basis is `Z = Q[:, rank..]`, applied through the
    /// reflectors and never formed; the same factors give the multipliers.
    /// Returns false when the working rows are dependent.
    fn factor_work(&mut self) -> bool {
        let (ny, w) = (self.ny, self.work.len());
        if self.factor_unit_rows() {
            return true;
        }
        for (k, &i) in self.work.iter().enumerate() {
            let nr = 1.0 / self.row_norm[i].max(f64::MIN_POSITIVE);
            let (src, dst) = (
                &self.g[i * ny..(i + 1) * ny],
                &mut self.gw[k * ny..(k + 1) * ny],
            );
            for (d, s) in dst.iter_mut().zip(src) {
                *d = s * nr;
            }
        }
        let r = if w > 0 {
            qr_pivot(
                &mut self.gw[..ny * w],
                ny,
                w,
                &mut self.tau,
                &mut self.perm,
                &mut self.norms,
                self.rank_tol,
                1.0,
            )
        } else {
            0
        };
        self.rank = r;
        self.nz = ny - r;
        self.z_sel = false;
        r == w
    }

    /// When every working row has a single non-zero, in distinct columns,
    /// Z is the selection of the other coordinates: no factorisation.
    fn factor_unit_rows(&mut self) -> bool {
        let (ny, w) = (self.ny, self.work.len());
        if w > ny {
            return false;
        }
        self.col_used[..ny].fill(false);
        for k in 0..w {
            let row = &self.g[self.work[k] * ny..(self.work[k] + 1) * ny];
            let mut col = None;
            for (j, &v) in row.iter().enumerate() {
                if v != 0.0 {
                    if col.is_some() {
                        return false;
                    }
                    col = Some(j);
                }
            }
            match col {
                Some(j) if !self.col_used[j] => {
                    self.col_used[j] = true;
                    self.wcol[k] = j;
                }
                _ => return false,
            }
        }
        let mut c = 0;
        for j in 0..ny {
            if !self.col_used[j] {
                self.zsel[c] = j;
                c += 1;
            }
        }
        self.rank = w;
        self.nz = c;
        self.z_sel = true;
        true
    }

    /// Step `p = Z s` to a minimiser of the face (basic least-squares
    /// solution of `F Z s ≈ f − F y` by pivoted QR).
    fn face_step(&mut self) {
        let (ny, mf, nz) = (self.ny, self.mf, self.nz);
        self.residual();
        self.p[..ny].fill(0.0);
        if nz == 0 || mf == 0 {
            return;
        }
        if self.z_sel {
            for c in 0..nz {
                let j = self.zsel[c];
                self.fz[c * mf..(c + 1) * mf].copy_from_slice(&self.fm[j * mf..(j + 1) * mf]);
            }
        } else {
            // Row i of F Z is (Qᵀ f_i)[rank..].
            let (r, w) = (self.rank, self.work.len().max(1));
            let u = &mut self.s[..ny];
            for i in 0..mf {
                for (j, v) in u.iter_mut().enumerate() {
                    *v = self.fm[j * mf + i];
                }
                apply_qt(&self.gw[..ny * w], ny, r, &self.tau, u);
                for c in 0..nz {
                    self.fz[c * mf + i] = u[r + c];
                }
            }
        }
        let r2 = qr_pivot(
            &mut self.fz[..mf * nz],
            mf,
            nz,
            &mut self.tau2,
            &mut self.perm2,
            &mut self.norms,
            self.rank_tol,
            0.0,
        );
        // Pivots are cut relative to the largest column of F Z; where the
        // face leaves nothing but round-off of F, that would take the
        // round-off for directions: then there is no step.
        let r2 = if r2 > 0 && self.fz[0].abs() <= self.rank_tol * self.fnorm {
            0
        } else {
            r2
        };
        self.t[..mf].copy_from_slice(&self.r[..mf]);
        apply_qt(&self.fz[..mf * nz], mf, r2, &self.tau2, &mut self.t[..mf]);
        solve_upper(&self.fz[..mf * nz], mf, r2, &mut self.t[..mf]);
        if self.z_sel {
            for k in 0..r2 {
                self.p[self.zsel[self.perm2[k]]] += self.t[k];
            }
        } else {
            // p = Z s = Q [0; s].
            let (r, w) = (self.rank, self.work.len().max(1));
            for k in 0..r2 {
                self.p[r + self.perm2[k]] = self.t[k];
            }
            apply_q(&self.gw[..ny * w], ny, r, &self.tau, &mut self.p[..ny]);
        }
    }

    /// `r = f − F y`.
    fn residual(&mut self) {
        let (ny, mf) = (self.ny, self.mf);
        self.r[..mf].copy_from_slice(&self.f[..mf]);
        for j in 0..ny {
            let yj = self.y[j];
            if yj != 0.0 {
                axpy(-yj, &self.fm[j * mf..(j + 1) * mf], &mut self.r[..mf]);
            }
        }
    }

    /// Multipliers of the working rows at the current iterate
    /// (`G_Wᵀ μ = Fᵀ(f − F y)`), from the factors of [`Self::factor_work`].
    fn multipliers(&mut self) {
        let (ny, mf, w) = (self.ny, self.mf, self.work.len());
        for j in 0..ny {
            self.t[j] = dot(&self.fm[j * mf..(j + 1) * mf], &self.r[..mf]);
        }
        if self.z_sel {
            for k in 0..w {
                let (i, j) = (self.work[k], self.wcol[k]);
                self.mu[k] = self.t[j] / self.g[i * ny + j];
            }
            return;
        }
        let r = self.rank;
        apply_qt(
            &self.gw[..ny * w.max(1)],
            ny,
            r,
            &self.tau,
            &mut self.t[..ny],
        );
        solve_upper(&self.gw[..ny * w.max(1)], ny, r, &mut self.t[..ny]);
        self.mu[..w].fill(0.0);
        for k in 0..r {
            self.mu[self.perm[k]] = self.t[k];
        }
        for (k, &i) in self.work.iter().enumerate() {
            self.mu[k] /= self.row_norm[i].max(f64::MIN_POSITIVE);
        }
    }

    /// Tries to start on the face of the guessed working set (already in
    /// `self.work`): moves `y` onto the face and to its minimiser; keeps it
    /// when feasible, else restores the cold start.
    fn try_warm(&mut self, y0: &mut [f64]) -> bool {
        let ny = self.ny;
        y0[..ny].copy_from_slice(&self.y[..ny]);
        if self.work.is_empty() || self.work.len() > ny || !self.factor_work() {
            return false;
        }
        let w = self.work.len();
        if self.z_sel {
            // Unit rows: move each working coordinate onto its bound.
            for k in 0..w {
                let (i, j) = (self.work[k], self.wcol[k]);
                self.y[j] = self.h[i] / self.g[i * ny + j];
            }
            return self.finish_warm(y0);
        }
        // Minimum-norm δ with G̃_W (y + δ) = t̃: G̃_W = P R₁ᵀ Q₁ᵀ.
        for k in 0..w {
            let i = self.work[self.perm[k]];
            self.s[k] = (self.h[i] - self.g_row_dot(i, &y0[..ny]))
                / self.row_norm[i].max(f64::MIN_POSITIVE);
        }
        solve_upper_t(&self.gw[..ny * w], ny, w, &mut self.s[..w]);
        self.t[..ny].fill(0.0);
        self.t[..w].copy_from_slice(&self.s[..w]);
        apply_q(&self.gw[..ny * w], ny, w, &self.tau, &mut self.t[..ny]);
        for j in 0..ny {
            self.y[j] += self.t[j];
        }
        self.finish_warm(y0)
    }

    /// Steps to the face minimiser; keeps it when feasible.
    fn finish_warm(&mut self, y0: &[f64]) -> bool {
        let ny = self.ny;
        self.face_step();
        for j in 0..ny {
            self.y[j] += self.p[j];
        }
        // Slacks at the new point; feasible when no row is violated.
        let mut worst = 0.0_f64;
        for i in 0..self.mi {
            let d = self.h[i] - self.g_row_dot(i, &self.y[..ny]);
            worst = worst.max(-d / (1.0 + self.row_norm[i]));
            self.slack[i] = d.max(0.0);
        }
        if worst <= 1e-12 {
            true
        } else {
            self.y[..ny].copy_from_slice(&y0[..ny]);
            false
        }
    }

    /// Solves from the feasible start in `y`, first trying the working-set
    /// guess in `work`. `y0` is scratch of length ≥ ny. Returns the outcome
    /// and the iteration count.
    pub fn solve(&mut self, max_iter: u32, y0: &mut [f64]) -> (QpOutcome, u32) {
        let (ny, mi) = (self.ny, self.mi);
        for i in 0..mi {
            let g = self.g_row(i);
            self.row_norm[i] = dot(g, g).sqrt();
        }
        self.mscale = self.compute_grad_scale();
        self.z_sel = false;
        let warm = self.try_warm(y0);
        if !warm {
            self.work.clear();
        }
        self.in_work[..mi].fill(false);
        for &i in &self.work {
            self.in_work[i] = true;
        }
        if !warm {
            self.refresh_slack();
        }
        let mscale = self.mscale;
        let mut iter = 0;
        // `fresh`: the factorisation matches the working set; `at_min`: y
        // minimises the objective on the working face (after a full step).
        let mut fresh = warm;
        let mut at_min = warm;
        loop {
            iter += 1;
            if iter > max_iter {
                return (QpOutcome::Capped, iter - 1);
            }
            let bland = iter > BLAND_AFTER;
            if !fresh {
                self.factor_work();
                fresh = true;
            }
            if !at_min {
                self.face_step();
                let pmax = self.p[..ny].iter().fold(0.0_f64, |a, &b| a.max(b.abs()));
                let ymax = self.y[..ny].iter().fold(0.0_f64, |a, &b| a.max(b.abs()));
                if pmax > 1e-14 * (1.0 + ymax) {
                    // Ratio test.
                    let mut alpha = 1.0_f64;
                    let mut block: Option<usize> = None;
                    for i in 0..mi {
                        let gp = dot(self.g_row(i), &self.p[..ny]);
                        self.gp[i] = gp;
                        if self.in_work[i] || gp <= 1e-14 * self.row_norm[i] * pmax {
                            continue;
                        }
                        let a = self.slack[i] / gp;
                        if a < alpha || (bland && a == alpha && block.is_some_and(|b| i < b)) {
                            alpha = a;
                            block = Some(i);
                        }
                    }
                    for j in 0..ny {
                        self.y[j] += alpha * self.p[j];
                    }
                    for i in 0..mi {
                        self.slack[i] = (self.slack[i] - alpha * self.gp[i]).max(0.0);
                    }
                    match block {
                        Some(i) => {
                            self.slack[i] = 0.0;
                            self.work.push(i);
                            self.in_work[i] = true;
                            fresh = false;
                        }
                        None => at_min = true,
                    }
                    continue;
                }
            }
            // At the face minimiser: check the multipliers.
            let w = self.work.len();
            if w == 0 {
                return (QpOutcome::Optimal, iter);
            }
            self.residual();
            self.multipliers();
            let mut drop: Option<usize> = None;
            let mut most = -1e-10 * mscale;
            for k in 0..w {
                if self.mu[k] < most {
                    if bland {
                        if drop.is_none_or(|d| self.work[k] < self.work[d]) {
                            drop = Some(k);
                        }
                    } else {
                        most = self.mu[k];
                        drop = Some(k);
                    }
                }
            }
            match drop {
                None => return (QpOutcome::Optimal, iter),
                Some(k) => {
                    let i = self.work.remove(k);
                    self.in_work[i] = false;
                    fresh = false;
                    at_min = false;
                }
            }
        }
    }
}

/// `Σ a_i b_i`.
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `y ← y + a x`.
#[inline]
pub(crate) fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}
