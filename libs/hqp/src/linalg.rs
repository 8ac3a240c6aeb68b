//! Small dense helpers over nalgebra used by the clarabel backend and the
//! baselines (these allocate; the native backend has its own kernels).

use nalgebra::{DMatrix, DVector, SVD};

/// Orthonormal basis of the null space of `r` (rows × p): the right singular
/// vectors whose singular value is at most `tol`. Rows should be normalised
/// by the caller so that `tol` is relative.
pub(crate) fn null_space(r: &DMatrix<f64>, tol: f64) -> DMatrix<f64> {
    let p = r.ncols();
    if r.nrows() == 0 || p == 0 {
        return DMatrix::identity(p, p);
    }
    let rows = r.nrows().max(p);
    let mut padded = DMatrix::zeros(rows, p);
    padded.view_mut((0, 0), (r.nrows(), p)).copy_from(r);
    let svd = SVD::new(padded, false, true);
    let Some(v_t) = svd.v_t else {
        return DMatrix::zeros(p, 0);
    };
    let keep: Vec<usize> = (0..p).filter(|&i| svd.singular_values[i] <= tol).collect();
    DMatrix::from_fn(p, keep.len(), |i, j| v_t[(keep[j], i)])
}

/// Minimum-norm least-squares solution of `F y ≈ f` (pseudo-inverse with a
/// relative singular-value cut `tol`).
pub(crate) fn lstsq(f_mat: &DMatrix<f64>, f: &DVector<f64>, tol: f64) -> DVector<f64> {
    let p = f_mat.ncols();
    if f_mat.nrows() == 0 || p == 0 {
        return DVector::zeros(p);
    }
    let svd = SVD::new(f_mat.clone(), true, true);
    let smax = svd.singular_values.iter().fold(0.0_f64, |a, &b| a.max(b));
    let cut = tol * smax.max(f64::MIN_POSITIVE);
    match svd.solve(f, cut) {
        Ok(y) => y,
        Err(_) => DVector::zeros(p),
    }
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
