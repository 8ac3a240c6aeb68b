//! Dense primal active-set solver for one level:
//! `min ½‖F y − f‖²` subject to `G y ≤ h`, from a feasible start.
//!
//! # Method
//!
//! Every iteration solves the equality-constrained least squares on the
//! working set through the null space of the working rows (Householder QR
//! of the normalised working rows with column pivoting, rank cut
//! [`crate::Tolerances::rank`]), takes a step to the face minimiser (pivoted QR
//! least squares, basic solution), and either stops at a blocking row (added) or
//! checks the multipliers (the most negative one is dropped). The working
//! rows stay linearly independent: a blocking row always has a component
//! in the current null space. After [`BLAND_AFTER`] iterations the choices
//! switch to the smallest index (Bland's rule) so degenerate vertices
//! cannot cycle; a hard cap ends the solve as failed.
//!
//! A guessed working set is tried first: `y` moves onto its face and to
//! the face minimiser, and the point is kept when no row is violated by
//! more than [`crate::Tolerances::warm_feasibility`]; else the solve starts
//! cold from the given feasible point.
//!
//! # Tolerances
//!
//! From [`QpWork::tol`]: `rank` cuts the working rows and the face least
//! squares, `zero_step` decides that a step is no step, `blocking` which
//! rows a step can run into, `drop_multiplier` which negative multiplier
//! is negative enough to drop its row.
//!
//! # Workspace
//!
//! All buffers live in [`QpWork`] and only grow; a solve of a size seen
//! before does not allocate.

// Dense kernels index several buffers with one loop variable.
#![allow(clippy::needless_range_loop)]

use crate::Tolerances;
use crate::qr::{apply_q, apply_qt, qr_pivot, solve_upper, solve_upper_t};

/// Iterations after which ties are broken by the smallest index.
pub(crate) const BLAND_AFTER: u32 = 24;

/// Problem data, state and scratch of the level solver (column-major).
///
/// The QP is `min ½‖F y − f‖²` subject to `G y ≤ h` over `n_vars`
/// unknowns `y`. The first block of fields is the problem and the answer,
/// filled and read by the hierarchy; the rest is the solver's own state
/// and scratch, sized by [`Self::reserve`].
#[derive(Debug, Default, Clone)]
pub(crate) struct QpWork {
    /// Number of unknowns `ny` (columns of `F` and `G`).
    pub n_vars: usize,
    /// Number of objective rows `mf` (rows of `F`).
    pub n_obj_rows: usize,
    /// Number of inequality rows `mi` (rows of `G`).
    pub n_ineq_rows: usize,
    /// `F` (mf × ny, column-major, leading dimension mf).
    pub obj_matrix: Vec<f64>,
    /// `f` (mf), the objective's target.
    pub obj_target: Vec<f64>,
    /// `G` (mi × ny, row-major: row `i` is `ineq_matrix[i·ny..(i+1)·ny]`).
    pub ineq_matrix: Vec<f64>,
    /// `h` (mi), the right-hand side of `G y ≤ h`.
    pub ineq_bound: Vec<f64>,
    /// Current iterate `y` (ny); holds the feasible start on entry.
    pub y: Vec<f64>,
    /// Working set: row indices of `G` held with equality, linearly
    /// independent, in the order they entered.
    pub working_set: Vec<usize>,
    /// Multiplier `μ` of each working row (same order as `working_set`),
    /// valid after a successful solve.
    pub multipliers: Vec<f64>,
    /// Tolerances (rank cut and the active-set thresholds).
    pub tol: Tolerances,
    /// `in_working_set[i]`: row `i` of `G` is in the working set (mi).
    in_working_set: Vec<bool>,
    /// `‖G_i‖` of every inequality row (mi).
    ineq_row_norms: Vec<f64>,
    /// `max(0, h_i − G_i y)` of every inequality row (mi).
    slack: Vec<f64>,
    /// `G_i p` of every inequality row for the current step `p` (mi).
    step_along_rows: Vec<f64>,
    /// `1 + max_j |F_jᵀ f| + ‖F‖²_F`, the scale of multipliers.
    gradient_scale: f64,
    /// `‖F‖_F`, the scale of the face least squares' rank cut.
    obj_matrix_norm: f64,
    /// True when the null space `Z` of the working rows is a selection of
    /// coordinates (`z_columns`): every working row has one non-zero, in
    /// `working_columns` (also the identity when there are no working rows).
    z_is_selection: bool,
    /// With `z_is_selection`, the coordinates that span `Z` (first
    /// `null_dim` entries, ny).
    z_columns: Vec<usize>,
    /// With `z_is_selection`, the column of the one non-zero of each
    /// working row (same order as `working_set`, ny).
    working_columns: Vec<usize>,
    /// With `z_is_selection`, columns taken by a working row (ny).
    column_in_working_set: Vec<bool>,
    /// The normalised working rows as columns (`G̃_Wᵀ`, ny × w), replaced
    /// in place by their pivoted QR factors (R above, reflectors below).
    working_qr: Vec<f64>,
    /// `F Z` (mf × null_dim), replaced in place by its pivoted QR factors.
    face_qr: Vec<f64>,
    /// `f − F y` (mf), the objective residual at `y`.
    obj_residual: Vec<f64>,
    /// The step `p = Z s` to the face minimiser (ny).
    step: Vec<f64>,
    /// Right-hand side and solution of the triangular solves (face least
    /// squares, multipliers, warm-start projection; max(mi, ny, mf)).
    solve_rhs: Vec<f64>,
    /// A row of `F` rotated by `Qᵀ` of the working rows (ny).
    rotated_obj_row: Vec<f64>,
    /// Scaled distances of the guessed working rows to their bounds (ny).
    warm_targets: Vec<f64>,
    /// Householder scalars of `working_qr` (ny).
    working_tau: Vec<f64>,
    /// Householder scalars of `face_qr` (ny).
    face_tau: Vec<f64>,
    /// Column order of `working_qr` (ny).
    working_perm: Vec<usize>,
    /// Column order of `face_qr` (ny).
    face_perm: Vec<usize>,
    /// Column norms, scratch of both pivoted QRs (ny).
    qr_col_norms: Vec<f64>,
    /// Dimension of the null space `Z` of the working rows.
    null_dim: usize,
    /// Numerical rank of the working rows.
    working_rank: usize,
}

/// How a level solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum QpOutcome {
    /// KKT conditions hold.
    Optimal,
    /// Iteration cap reached.
    Capped,
}

/// Result of [`QpWork::solve`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct QpResult {
    /// How the solve ended.
    pub outcome: QpOutcome,
    /// Active-set iterations spent.
    pub iterations: u32,
}

fn grow(v: &mut Vec<f64>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

impl QpWork {
    /// Makes every buffer large enough for problems up to these sizes.
    pub fn reserve(&mut self, ny: usize, mf: usize, mi: usize) {
        grow(&mut self.obj_matrix, mf * ny);
        grow(&mut self.obj_target, mf);
        grow(&mut self.ineq_matrix, mi * ny);
        grow(&mut self.ineq_bound, mi);
        grow(&mut self.y, ny);
        grow(&mut self.multipliers, ny.max(1));
        grow(&mut self.ineq_row_norms, mi);
        grow(&mut self.slack, mi);
        grow(&mut self.step_along_rows, mi);
        grow(&mut self.working_qr, ny * ny);
        grow(&mut self.face_qr, mf * ny);
        grow(&mut self.obj_residual, mf.max(ny));
        grow(&mut self.step, ny);
        grow(&mut self.solve_rhs, mi.max(ny).max(mf));
        grow(&mut self.rotated_obj_row, ny);
        grow(&mut self.warm_targets, ny);
        grow(&mut self.working_tau, ny);
        grow(&mut self.face_tau, ny);
        grow(&mut self.qr_col_norms, ny.max(1));
        grow(&mut self.obj_residual, mf.max(ny));
        if self.working_perm.len() < ny {
            self.working_perm.resize(ny, 0);
            self.face_perm.resize(ny, 0);
        }
        for v in [&mut self.z_columns, &mut self.working_columns] {
            if v.len() < ny {
                v.resize(ny, 0);
            }
        }
        if self.column_in_working_set.len() < ny {
            self.column_in_working_set.resize(ny, false);
        }
        if self.in_working_set.len() < mi {
            self.in_working_set.resize(mi, false);
        }
        self.working_set.clear();
        if self.working_set.capacity() < ny {
            self.working_set.reserve(ny);
        }
    }

    /// Sets the sizes and clears the data (allocates only when a size
    /// exceeds what [`Self::reserve`] prepared).
    pub fn reset(&mut self, ny: usize, mf: usize, mi: usize) {
        self.reserve(ny, mf, mi);
        self.n_vars = ny;
        self.n_obj_rows = mf;
        self.n_ineq_rows = mi;
        self.obj_matrix[..mf * ny].fill(0.0);
        self.ineq_matrix[..mi * ny].fill(0.0);
        self.y[..ny].fill(0.0);
    }

    /// `F[i, j]`.
    pub fn set_f(&mut self, i: usize, j: usize, v: f64) {
        self.obj_matrix[j * self.n_obj_rows + i] = v;
    }

    /// `G[i, j]`.
    pub fn set_g(&mut self, i: usize, j: usize, v: f64) {
        self.ineq_matrix[i * self.n_vars + j] = v;
    }

    /// Row `i` of `G`.
    fn g_row(&self, i: usize) -> &[f64] {
        &self.ineq_matrix[i * self.n_vars..(i + 1) * self.n_vars]
    }

    fn g_row_dot(&self, i: usize, x: &[f64]) -> f64 {
        dot(self.g_row(i), &x[..self.n_vars])
    }

    /// `½‖F y − f‖²` at the current iterate.
    pub fn objective(&self) -> f64 {
        let (ny, mf) = (self.n_vars, self.n_obj_rows);
        let mut s = 0.0;
        for i in 0..mf {
            let fy: f64 = (0..ny)
                .map(|j| self.obj_matrix[j * mf + i] * self.y[j])
                .sum();
            s += (fy - self.obj_target[i]).powi(2);
        }
        0.5 * s
    }

    /// Scale of the gradient, for relative multiplier tolerances (computed
    /// by [`Self::solve`]; `F` and `f` do not change during a solve).
    pub fn grad_scale(&self) -> f64 {
        self.gradient_scale
    }

    /// The gradient scale, and `‖F‖_F` into `fnorm`.
    fn compute_grad_scale(&mut self) -> f64 {
        let (ny, mf) = (self.n_vars, self.n_obj_rows);
        let mut fnorm2 = 0.0;
        let mut ftf = 0.0_f64;
        if mf > 0 {
            let f = &self.obj_target[..mf];
            for col in self.obj_matrix[..mf * ny].chunks_exact(mf) {
                fnorm2 += dot(col, col);
                ftf = ftf.max(dot(col, f).abs());
            }
        }
        self.obj_matrix_norm = fnorm2.sqrt();
        1.0 + ftf + fnorm2
    }

    /// `slack_i = max(0, h_i − G_i y)` for every row.
    fn refresh_slack(&mut self) {
        for i in 0..self.n_ineq_rows {
            self.slack[i] =
                (self.ineq_bound[i] - self.g_row_dot(i, &self.y[..self.n_vars])).max(0.0);
        }
    }

    /// Pivoted QR of the normalised working rows (`G̃_Wᵀ = Q R`, ny × w) in
    /// `gw`: the null-space basis is `Z = Q[:, rank..]`, applied through the
    /// reflectors and never formed; the same factors give the multipliers.
    /// Returns false when the working rows are dependent.
    fn factor_work(&mut self) -> bool {
        let (ny, w) = (self.n_vars, self.working_set.len());
        if self.factor_unit_rows() {
            return true;
        }
        for (k, &i) in self.working_set.iter().enumerate() {
            let nr = 1.0 / self.ineq_row_norms[i].max(f64::MIN_POSITIVE);
            let (src, dst) = (
                &self.ineq_matrix[i * ny..(i + 1) * ny],
                &mut self.working_qr[k * ny..(k + 1) * ny],
            );
            for (d, s) in dst.iter_mut().zip(src) {
                *d = s * nr;
            }
        }
        let r = if w > 0 {
            qr_pivot(
                &mut self.working_qr[..ny * w],
                ny,
                w,
                &mut self.working_tau,
                &mut self.working_perm,
                &mut self.qr_col_norms,
                self.tol.rank,
                1.0,
            )
        } else {
            0
        };
        self.working_rank = r;
        self.null_dim = ny - r;
        self.z_is_selection = false;
        r == w
    }

    /// When every working row has a single non-zero, in distinct columns,
    /// Z is the selection of the other coordinates: no factorisation.
    fn factor_unit_rows(&mut self) -> bool {
        let (ny, w) = (self.n_vars, self.working_set.len());
        if w > ny {
            return false;
        }
        self.column_in_working_set[..ny].fill(false);
        for k in 0..w {
            let row = &self.ineq_matrix[self.working_set[k] * ny..(self.working_set[k] + 1) * ny];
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
                Some(j) if !self.column_in_working_set[j] => {
                    self.column_in_working_set[j] = true;
                    self.working_columns[k] = j;
                }
                _ => return false,
            }
        }
        let mut c = 0;
        for j in 0..ny {
            if !self.column_in_working_set[j] {
                self.z_columns[c] = j;
                c += 1;
            }
        }
        self.working_rank = w;
        self.null_dim = c;
        self.z_is_selection = true;
        true
    }

    /// Step `p = Z s` to a minimiser of the face (basic least-squares
    /// solution of `F Z s ≈ f − F y` by pivoted QR).
    fn face_step(&mut self) {
        let (ny, mf, nz) = (self.n_vars, self.n_obj_rows, self.null_dim);
        self.update_residual();
        self.step[..ny].fill(0.0);
        if nz == 0 || mf == 0 {
            return;
        }
        if self.z_is_selection {
            for c in 0..nz {
                let j = self.z_columns[c];
                self.face_qr[c * mf..(c + 1) * mf]
                    .copy_from_slice(&self.obj_matrix[j * mf..(j + 1) * mf]);
            }
        } else {
            // Row i of F Z is (Qᵀ f_i)[rank..].
            let (r, w) = (self.working_rank, self.working_set.len().max(1));
            let u = &mut self.rotated_obj_row[..ny];
            for i in 0..mf {
                for (j, v) in u.iter_mut().enumerate() {
                    *v = self.obj_matrix[j * mf + i];
                }
                apply_qt(&self.working_qr[..ny * w], ny, r, &self.working_tau, u);
                for c in 0..nz {
                    self.face_qr[c * mf + i] = u[r + c];
                }
            }
        }
        let r2 = qr_pivot(
            &mut self.face_qr[..mf * nz],
            mf,
            nz,
            &mut self.face_tau,
            &mut self.face_perm,
            &mut self.qr_col_norms,
            self.tol.rank,
            0.0,
        );
        // Pivots are cut relative to the largest column of F Z; where the
        // face leaves nothing but round-off of F, that would take the
        // round-off for directions: then there is no step.
        let r2 = if r2 > 0 && self.face_qr[0].abs() <= self.tol.rank * self.obj_matrix_norm {
            0
        } else {
            r2
        };
        self.solve_rhs[..mf].copy_from_slice(&self.obj_residual[..mf]);
        apply_qt(
            &self.face_qr[..mf * nz],
            mf,
            r2,
            &self.face_tau,
            &mut self.solve_rhs[..mf],
        );
        solve_upper(&self.face_qr[..mf * nz], mf, r2, &mut self.solve_rhs[..mf]);
        if self.z_is_selection {
            for k in 0..r2 {
                self.step[self.z_columns[self.face_perm[k]]] += self.solve_rhs[k];
            }
        } else {
            // p = Z s = Q [0; s].
            let (r, w) = (self.working_rank, self.working_set.len().max(1));
            for k in 0..r2 {
                self.step[r + self.face_perm[k]] = self.solve_rhs[k];
            }
            apply_q(
                &self.working_qr[..ny * w],
                ny,
                r,
                &self.working_tau,
                &mut self.step[..ny],
            );
        }
    }

    /// `r = f − F y`.
    fn update_residual(&mut self) {
        let (ny, mf) = (self.n_vars, self.n_obj_rows);
        self.obj_residual[..mf].copy_from_slice(&self.obj_target[..mf]);
        for j in 0..ny {
            let yj = self.y[j];
            if yj != 0.0 {
                axpy(
                    -yj,
                    &self.obj_matrix[j * mf..(j + 1) * mf],
                    &mut self.obj_residual[..mf],
                );
            }
        }
    }

    /// Multipliers of the working rows at the current iterate
    /// (`G_Wᵀ μ = Fᵀ(f − F y)`), from the factors of [`Self::factor_work`].
    fn multipliers(&mut self) {
        let (ny, mf, w) = (self.n_vars, self.n_obj_rows, self.working_set.len());
        for j in 0..ny {
            self.solve_rhs[j] = dot(
                &self.obj_matrix[j * mf..(j + 1) * mf],
                &self.obj_residual[..mf],
            );
        }
        if self.z_is_selection {
            for k in 0..w {
                let (i, j) = (self.working_set[k], self.working_columns[k]);
                self.multipliers[k] = self.solve_rhs[j] / self.ineq_matrix[i * ny + j];
            }
            return;
        }
        let r = self.working_rank;
        apply_qt(
            &self.working_qr[..ny * w.max(1)],
            ny,
            r,
            &self.working_tau,
            &mut self.solve_rhs[..ny],
        );
        solve_upper(
            &self.working_qr[..ny * w.max(1)],
            ny,
            r,
            &mut self.solve_rhs[..ny],
        );
        self.multipliers[..w].fill(0.0);
        for k in 0..r {
            self.multipliers[self.working_perm[k]] = self.solve_rhs[k];
        }
        for (k, &i) in self.working_set.iter().enumerate() {
            self.multipliers[k] /= self.ineq_row_norms[i].max(f64::MIN_POSITIVE);
        }
    }

    /// Tries to start on the face of the guessed working set (already in
    /// `self.working_set`): moves `y` onto the face and to its minimiser; keeps it
    /// when feasible, else restores the cold start.
    fn try_warm(&mut self, y0: &mut [f64]) -> bool {
        let ny = self.n_vars;
        y0[..ny].copy_from_slice(&self.y[..ny]);
        if self.working_set.is_empty() || self.working_set.len() > ny || !self.factor_work() {
            return false;
        }
        let w = self.working_set.len();
        if self.z_is_selection {
            // Unit rows: move each working coordinate onto its bound.
            for k in 0..w {
                let (i, j) = (self.working_set[k], self.working_columns[k]);
                self.y[j] = self.ineq_bound[i] / self.ineq_matrix[i * ny + j];
            }
            return self.finish_warm(y0);
        }
        // Minimum-norm δ with G̃_W (y + δ) = t̃: G̃_W = P R₁ᵀ Q₁ᵀ.
        for k in 0..w {
            let i = self.working_set[self.working_perm[k]];
            self.warm_targets[k] = (self.ineq_bound[i] - self.g_row_dot(i, &y0[..ny]))
                / self.ineq_row_norms[i].max(f64::MIN_POSITIVE);
        }
        solve_upper_t(
            &self.working_qr[..ny * w],
            ny,
            w,
            &mut self.warm_targets[..w],
        );
        self.solve_rhs[..ny].fill(0.0);
        self.solve_rhs[..w].copy_from_slice(&self.warm_targets[..w]);
        apply_q(
            &self.working_qr[..ny * w],
            ny,
            w,
            &self.working_tau,
            &mut self.solve_rhs[..ny],
        );
        for j in 0..ny {
            self.y[j] += self.solve_rhs[j];
        }
        self.finish_warm(y0)
    }

    /// Steps to the face minimiser; keeps it when feasible.
    fn finish_warm(&mut self, y0: &[f64]) -> bool {
        let ny = self.n_vars;
        self.face_step();
        for j in 0..ny {
            self.y[j] += self.step[j];
        }
        // Slacks at the new point; feasible when no row is violated.
        let mut worst = 0.0_f64;
        for i in 0..self.n_ineq_rows {
            let d = self.ineq_bound[i] - self.g_row_dot(i, &self.y[..ny]);
            worst = worst.max(-d / (1.0 + self.ineq_row_norms[i]));
            self.slack[i] = d.max(0.0);
        }
        if worst <= self.tol.warm_feasibility {
            true
        } else {
            self.y[..ny].copy_from_slice(&y0[..ny]);
            false
        }
    }

    /// Solves from the feasible start in `y`, first trying the working-set
    /// guess in `working_set`. `y0` is scratch of length ≥ ny.
    pub fn solve(&mut self, max_iter: u32, y0: &mut [f64]) -> QpResult {
        let (ny, mi) = (self.n_vars, self.n_ineq_rows);
        for i in 0..mi {
            let g = self.g_row(i);
            self.ineq_row_norms[i] = dot(g, g).sqrt();
        }
        self.gradient_scale = self.compute_grad_scale();
        self.z_is_selection = false;
        let warm = self.try_warm(y0);
        if !warm {
            self.working_set.clear();
        }
        self.in_working_set[..mi].fill(false);
        for &i in &self.working_set {
            self.in_working_set[i] = true;
        }
        if !warm {
            self.refresh_slack();
        }
        let mscale = self.gradient_scale;
        let mut iter = 0;
        // `fresh`: the factorisation matches the working set; `at_min`: y
        // minimises the objective on the working face (after a full step).
        let mut fresh = warm;
        let mut at_min = warm;
        loop {
            iter += 1;
            if iter > max_iter {
                return QpResult {
                    outcome: QpOutcome::Capped,
                    iterations: iter - 1,
                };
            }
            let bland = iter > BLAND_AFTER;
            if !fresh {
                self.factor_work();
                fresh = true;
            }
            if !at_min {
                self.face_step();
                let pmax = self.step[..ny].iter().fold(0.0_f64, |a, &b| a.max(b.abs()));
                let ymax = self.y[..ny].iter().fold(0.0_f64, |a, &b| a.max(b.abs()));
                if pmax > self.tol.zero_step * (1.0 + ymax) {
                    // Ratio test.
                    let mut alpha = 1.0_f64;
                    let mut block: Option<usize> = None;
                    for i in 0..mi {
                        let gp = dot(self.g_row(i), &self.step[..ny]);
                        self.step_along_rows[i] = gp;
                        if self.in_working_set[i]
                            || gp <= self.tol.blocking * self.ineq_row_norms[i] * pmax
                        {
                            continue;
                        }
                        let a = self.slack[i] / gp;
                        if a < alpha || (bland && a == alpha && block.is_some_and(|b| i < b)) {
                            alpha = a;
                            block = Some(i);
                        }
                    }
                    for j in 0..ny {
                        self.y[j] += alpha * self.step[j];
                    }
                    for i in 0..mi {
                        self.slack[i] = (self.slack[i] - alpha * self.step_along_rows[i]).max(0.0);
                    }
                    match block {
                        Some(i) => {
                            self.slack[i] = 0.0;
                            self.working_set.push(i);
                            self.in_working_set[i] = true;
                            fresh = false;
                        }
                        None => at_min = true,
                    }
                    continue;
                }
            }
            // At the face minimiser: check the multipliers.
            let w = self.working_set.len();
            if w == 0 {
                return QpResult {
                    outcome: QpOutcome::Optimal,
                    iterations: iter,
                };
            }
            self.update_residual();
            self.multipliers();
            let mut drop: Option<usize> = None;
            let mut most = -self.tol.drop_multiplier * mscale;
            for k in 0..w {
                if self.multipliers[k] < most {
                    if bland {
                        if drop.is_none_or(|d| self.working_set[k] < self.working_set[d]) {
                            drop = Some(k);
                        }
                    } else {
                        most = self.multipliers[k];
                        drop = Some(k);
                    }
                }
            }
            match drop {
                None => {
                    return QpResult {
                        outcome: QpOutcome::Optimal,
                        iterations: iter,
                    };
                }
                Some(k) => {
                    let i = self.working_set.remove(k);
                    self.in_working_set[i] = false;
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
