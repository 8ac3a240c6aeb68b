//! Small dense helpers over nalgebra used by the clarabel backend and the
//! baselines (these allocate; the native backend has its own kernels).

use nalgebra::DMatrix;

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
