//! Inequality-constrained least squares `min ½‖F y − f‖²` s.t. `G y ≤ h`
//! through clarabel, followed by an active-set polish that makes the answer
//! exact when the interior-point iterate identifies the active set.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

use crate::linalg::{eq_ls, lstsq};

/// Outcome of one least-squares QP.
#[derive(Debug, Clone)]
pub(crate) struct LsQpResult {
    /// The minimiser.
    pub y: DVector<f64>,
    /// Multiplier of each inequality row (0 for inactive rows).
    pub lambda: DVector<f64>,
    /// Exact (polished) answer; false for a raw interior-point iterate.
    pub exact: bool,
    /// False when clarabel did not return a usable answer.
    pub ok: bool,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// A clarabel solver kept for reuse while the problem shape stays the same.
pub(crate) struct CachedQp {
    rows: usize,
    cols: usize,
    solver: DefaultSolver<f64>,
}

fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(200)
        .build()
        .unwrap_or_default()
}

/// Dense upper triangle of `P` in CSC, explicit zeros kept.
fn csc_upper(p: &DMatrix<f64>) -> CscMatrix<f64> {
    let n = p.ncols();
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(p[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

/// Dense `A` in CSC, explicit zeros kept.
fn csc_full(a: &DMatrix<f64>) -> CscMatrix<f64> {
    let (m, n) = a.shape();
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::with_capacity(m * n);
    let mut nzval = Vec::with_capacity(m * n);
    colptr.push(0);
    for j in 0..n {
        for i in 0..m {
            rowval.push(i);
            nzval.push(a[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

fn run_clarabel(
    cache: &mut Option<CachedQp>,
    p: &DMatrix<f64>,
    q: &[f64],
    g: &DMatrix<f64>,
    h: &[f64],
) -> Option<(Vec<f64>, Vec<f64>, SolverStatus, u32)> {
    let pc = csc_upper(p);
    let ac = csc_full(g);
    let reuse = matches!(cache, Some(c) if c.rows == g.nrows() && c.cols == g.ncols());
    let mut updated = false;
    if reuse && let Some(c) = cache.as_mut() {
        updated = c.solver.update_P(&pc.nzval).is_ok()
            && c.solver.update_q(&q.to_vec()).is_ok()
            && c.solver.update_A(&ac.nzval).is_ok()
            && c.solver.update_b(&h.to_vec()).is_ok();
    }
    if !updated {
        let cones = [SupportedConeT::NonnegativeConeT(g.nrows())];
        let solver = DefaultSolver::new(&pc, q, &ac, h, &cones, settings()).ok()?;
        *cache = Some(CachedQp {
            rows: g.nrows(),
            cols: g.ncols(),
            solver,
        });
    }
    let c = cache.as_mut()?;
    c.solver.solve();
    let sol = &c.solver.solution;
    Some((sol.x.clone(), sol.z.clone(), sol.status, sol.iterations))
}

/// Solves `min ½‖F y − f‖²` s.t. `G y ≤ h`.
pub(crate) fn solve_lsqp(
    cache: &mut Option<CachedQp>,
    fm: &DMatrix<f64>,
    f: &DVector<f64>,
    g: &DMatrix<f64>,
    h: &DVector<f64>,
    rank_tol: f64,
) -> LsQpResult {
    let ny = fm.ncols();
    let mi = g.nrows();
    if mi == 0 {
        return LsQpResult {
            y: lstsq(fm, f, rank_tol),
            lambda: DVector::zeros(0),
            exact: true,
            ok: true,
            iterations: 0,
        };
    }
    let p = fm.transpose() * fm;
    let q = -(fm.transpose() * f);
    let Some((x, z, status, iterations)) = run_clarabel(cache, &p, q.as_slice(), g, h.as_slice())
    else {
        return LsQpResult {
            y: DVector::zeros(ny),
            lambda: DVector::zeros(mi),
            exact: false,
            ok: false,
            iterations: 0,
        };
    };
    let ok = matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved);
    let y_ipm = DVector::from_vec(x);
    let lam_ipm = DVector::from_vec(z);
    if !ok {
        return LsQpResult {
            y: y_ipm,
            lambda: lam_ipm,
            exact: false,
            ok: false,
            iterations,
        };
    }
    match polish(fm, f, g, h, &y_ipm, rank_tol) {
        Some((y, lambda)) => LsQpResult {
            y,
            lambda,
            exact: true,
            ok: true,
            iterations,
        },
        None => LsQpResult {
            y: y_ipm,
            lambda: lam_ipm,
            exact: false,
            ok: true,
            iterations,
        },
    }
}

/// Active-set refinement from the interior-point iterate: guess the active
/// rows from the slacks, solve the equality-constrained least squares,
/// then add violated rows / drop negative multipliers until the KKT
/// conditions hold (a few rounds at most).
fn polish(
    fm: &DMatrix<f64>,
    f: &DVector<f64>,
    g: &DMatrix<f64>,
    h: &DVector<f64>,
    y0: &DVector<f64>,
    rank_tol: f64,
) -> Option<(DVector<f64>, DVector<f64>)> {
    let mi = g.nrows();
    let row_scale: Vec<f64> = (0..mi)
        .map(|i| 1.0 + g.row(i).norm() * y0.norm().max(1.0) + h[i].abs())
        .collect();
    let slack = h - g * y0;
    let mut active: Vec<bool> = (0..mi).map(|i| slack[i] <= 1e-6 * row_scale[i]).collect();
    let grad_scale = 1.0 + (fm.transpose() * f).amax() + fm.norm_squared();
    for _ in 0..(2 * mi + 4) {
        let idx: Vec<usize> = (0..mi).filter(|&i| active[i]).collect();
        let gw = DMatrix::from_fn(idx.len(), g.ncols(), |r, c| g[(idx[r], c)]);
        let hw = DVector::from_fn(idx.len(), |r, _| h[idx[r]]);
        let (y, mu) = eq_ls(fm, f, &gw, &hw, rank_tol);
        let viol = g * &y - h;
        let (worst, wv) = (0..mi)
            .filter(|&i| !active[i])
            .map(|i| (i, viol[i] / row_scale[i]))
            .fold((usize::MAX, 1e-10), |a, b| if b.1 > a.1 { b } else { a });
        if worst != usize::MAX && wv > 1e-10 {
            active[worst] = true;
            continue;
        }
        // Multipliers by non-negative least squares: at a degenerate vertex
        // (more active rows than free directions) the minimum-norm
        // multipliers can be negative although a valid set exists.
        let grad = fm.transpose() * (fm * &y - f);
        let gt = gw.transpose();
        let mu_nn = nnls(&gt, &(-&grad));
        if (&gt * &mu_nn + &grad).amax() <= 1e-9 * grad_scale {
            let mut lambda = DVector::zeros(mi);
            for (r, &i) in idx.iter().enumerate() {
                lambda[i] = mu_nn[r];
            }
            return Some((y, lambda));
        }
        let (neg, nv) = mu
            .iter()
            .enumerate()
            .fold((usize::MAX, -1e-10 * grad_scale), |a, (r, &m)| {
                if m < a.1 { (r, m) } else { a }
            });
        if neg != usize::MAX && nv < -1e-10 * grad_scale {
            active[idx[neg]] = false;
            continue;
        }
        let mut lambda = DVector::zeros(mi);
        for (r, &i) in idx.iter().enumerate() {
            lambda[i] = mu[r].max(0.0);
        }
        return Some((y, lambda));
    }
    None
}

/// Lawson–Hanson non-negative least squares `min ‖E μ − t‖`, `μ ≥ 0`.
pub(crate) fn nnls(e: &DMatrix<f64>, t: &DVector<f64>) -> DVector<f64> {
    let m = e.ncols();
    let mut mu = DVector::zeros(m);
    let mut passive = vec![false; m];
    let scale = 1.0 + e.amax() * (1.0 + t.amax());
    for _ in 0..(3 * m + 3) {
        let w = e.transpose() * (t - e * &mu);
        let cand = (0..m).filter(|&j| !passive[j]).max_by(|&a, &b| w[a].total_cmp(&w[b]));
        let Some(j) = cand else { break };
        if w[j] <= 1e-12 * scale {
            break;
        }
        passive[j] = true;
        for _ in 0..(3 * m + 3) {
            let idx: Vec<usize> = (0..m).filter(|&k| passive[k]).collect();
            let ep = DMatrix::from_fn(e.nrows(), idx.len(), |r, c| e[(r, idx[c])]);
            let zp = lstsq(&ep, t, 1e-12);
            if zp.iter().all(|&v| v > 0.0) {
                mu.fill(0.0);
                for (c, &k) in idx.iter().enumerate() {
                    mu[k] = zp[c];
                }
                break;
            }
            // Step back to the boundary of the feasible region.
            let mut alpha = 1.0_f64;
            for (c, &k) in idx.iter().enumerate() {
                if zp[c] <= 0.0 {
                    let a = mu[k] / (mu[k] - zp[c]);
                    alpha = alpha.min(a);
                }
            }
            for (c, &k) in idx.iter().enumerate() {
                mu[k] += alpha * (zp[c] - mu[k]);
                if mu[k] <= 1e-15 {
                    mu[k] = 0.0;
                    passive[k] = false;
                }
            }
        }
    }
    mu
}
