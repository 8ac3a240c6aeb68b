//! One-sided Jacobi SVD on column-major slices, without allocation.
//!
//! Chosen over a bidiagonalising SVD for its accuracy on the small, widely
//! scaled matrices of a hierarchy: every singular value is computed to
//! high relative accuracy, and the full right basis `V` (n × n) comes out
//! even when there are fewer rows than columns, which gives null spaces
//! directly.

// Dense kernels index several buffers with one loop variable.
#![allow(clippy::needless_range_loop)]

/// Orthogonalises the columns of `w` (m × n, column-major) by plane
/// rotations, accumulating them in `v` (n × n, column-major, set to the
/// identity here). Afterwards `w = A V` has orthogonal columns whose norms
/// are the singular values of the input. A column pair is rotated only
/// when its inner product exceeds `rotation_tol` times the product of the
/// two norms ([`crate::Tolerances::jacobi_rotation`]). Returns the number
/// of sweeps.
pub(crate) fn jacobi_svd(
    w: &mut [f64],
    v: &mut [f64],
    m: usize,
    n: usize,
    rotation_tol: f64,
) -> u32 {
    v[..n * n].fill(0.0);
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let mut sweeps = 0;
    for _ in 0..60 {
        sweeps += 1;
        let mut rotated = false;
        for p in 0..n {
            for q in (p + 1)..n {
                let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                for i in 0..m {
                    let (a, b) = (w[p * m + i], w[q * m + i]);
                    alpha += a * a;
                    beta += b * b;
                    gamma += a * b;
                }
                if gamma == 0.0 || gamma.abs() <= rotation_tol * (alpha * beta).sqrt() {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let t = if zeta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                for i in 0..m {
                    let (a, b) = (w[p * m + i], w[q * m + i]);
                    w[p * m + i] = c * a - s * b;
                    w[q * m + i] = s * a + c * b;
                }
                for i in 0..n {
                    let (a, b) = (v[p * n + i], v[q * n + i]);
                    v[p * n + i] = c * a - s * b;
                    v[q * n + i] = s * a + c * b;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    sweeps
}

/// Norm of column `j` of a column-major m-row matrix.
pub(crate) fn col_norm(w: &[f64], m: usize, j: usize) -> f64 {
    w[j * m..(j + 1) * m]
        .iter()
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt()
}
