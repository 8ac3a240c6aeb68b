//! Small dense helpers over nalgebra used by the clarabel backend and the
//! baselines (these allocate; the native backend has its own kernels).

use nalgebra::{DMatrix, DVector};

use crate::jacobi::{col_norm, jacobi_svd};

/// Thin SVD pieces of `a` (m × p): `W = A V` (columns `σ_j u_j`), `σ`, `V`.
pub(crate) fn svd(a: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>, DMatrix<f64>) {
    let (m, p) = a.shape();
    let mut w = a.clone();
    let mut v = DMatrix::zeros(p, p);
    jacobi_svd(w.as_mut_slice(), v.as_mut_slice(), m, p);
    let s = (0..p).map(|j| col_norm(w.as_slice(), m, j)).collect();
    (w, s, v)
}

/// Orthonormal basis of the null space of `r` (rows × p): the right singular
/// vectors whose singular value is at most `tol`. Rows should be normalised
/// by the caller so that `tol` is relative.
pub(crate) fn null_space(r: &DMatrix<f64>, tol: f64) -> DMatrix<f64> {
    let p = r.ncols();
    if r.nrows() == 0 || p == 0 {
        return DMatrix::identity(p, p);
    }
    let (_, s, v) = svd(r);
    let keep: Vec<usize> = (0..p).filter(|&j| s[j] <= tol).collect();
    DMatrix::from_fn(p, keep.len(), |i, j| v[(i, keep[j])])
}

/// Minimum-norm least-squares solution of `F y ≈ f` (pseudo-inverse with a
/// relative singular-value cut `tol`).
pub(crate) fn lstsq(f_mat: &DMatrix<f64>, f: &DVector<f64>, tol: f64) -> DVector<f64> {
    let p = f_mat.ncols();
    if f_mat.nrows() == 0 || p == 0 {
        return DVector::zeros(p);
    }
    let (w, s, v) = svd(f_mat);
    let smax = s.iter().fold(0.0_f64, |a, &b| a.max(b));
    let cut = tol * smax.max(f64::MIN_POSITIVE);
    let mut y = DVector::zeros(p);
    for j in 0..p {
        if s[j] > cut {
            // u_j = w_j / σ_j; y += v_j (u_j · f) / σ_j
            let c = w.column(j).dot(f) / (s[j] * s[j]);
            y += v.column(j) * c;
        }
    }
    y
}
/// `min ½‖F y − f‖²` s.t. `G y = h`: returns `y` and the multipliers `μ`
/// with `F'(F y − f) + G' μ = 0` (least-squares `μ` when `G` is dependent).
pub(crate) fn eq_ls(
    f_mat: &DMatrix<f64>,
    f: &DVector<f64>,
    g: &DMatrix<f64>,
    h: &DVector<f64>,
    tol: f64,
) -> (DVector<f64>, DVector<f64>) {
    let p = f_mat.ncols();
    let (y_p, z) = if g.nrows() == 0 {
        (DVector::zeros(p), DMatrix::identity(p, p))
    } else {
        let mut gn = g.clone();
        for i in 0..gn.nrows() {
            let nr = gn.row(i).norm();
            if nr > 0.0 {
                gn.row_mut(i).scale_mut(1.0 / nr);
            }
        }
        (lstsq(g, h, tol), null_space(&gn, tol))
    };
    let fz = f_mat * &z;
    let rhs = f - f_mat * &y_p;
    let w = lstsq(&fz, &rhs, tol);
    let y = y_p + z * w;
    let grad = f_mat.transpose() * (f_mat * &y - f);
    let mu = if g.nrows() == 0 {
        DVector::zeros(0)
    } else {
        lstsq(&g.transpose(), &(-grad), tol)
    };
    (y, mu)
}
