//! Small dense helpers over nalgebra used by the baselines (these
//! allocate; the native backend has its own kernels).

use nalgebra::DMatrix;

use crate::jacobi::{col_norm, jacobi_svd};

/// Thin SVD pieces of an m × p matrix `A`, as the one-sided Jacobi method
/// leaves them.
pub(crate) struct ThinSvd {
    /// `W = A V` (m × p): column `j` is `σ_j u_j`.
    pub w: DMatrix<f64>,
    /// Singular values `σ_j` (p), in the order of the columns of `V`.
    pub sigma: Vec<f64>,
    /// Right singular vectors `V` (p × p).
    pub v: DMatrix<f64>,
}

/// The thin SVD of `a` (m × p) by one-sided Jacobi rotations, each taken
/// only above `rotation_tol` ([`crate::Tolerances::jacobi_rotation`]).
pub(crate) fn svd(a: &DMatrix<f64>, rotation_tol: f64) -> ThinSvd {
    let (m, p) = a.shape();
    let mut w = a.clone();
    let mut v = DMatrix::zeros(p, p);
    jacobi_svd(w.as_mut_slice(), v.as_mut_slice(), m, p, rotation_tol);
    let sigma = (0..p).map(|j| col_norm(w.as_slice(), m, j)).collect();
    ThinSvd { w, sigma, v }
}
