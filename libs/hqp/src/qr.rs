//! Householder QR with column pivoting on column-major slices, without
//! allocation: the rank-revealing factorisation of the native backend.
//!
//! `A P = Q R`, columns chosen by largest remaining norm; the numerical
//! rank is the number of pivots with `|R_kk| > tol · scale` (the caller
//! states `scale`: 1 for normalised rows, `|R_00|` for a relative cut).

// Dense kernels index several buffers with one loop variable.
#![allow(clippy::needless_range_loop)]

/// Factorises `a` (m × n, leading dimension m) in place: R in the upper
/// triangle, Householder vectors (unit first entry implied) below it,
/// scalars in `tau`, the column order in `perm`. `norms` is scratch (n).
/// Returns the rank: pivots stop once the largest remaining column norm
/// falls to `tol · scale` (if `scale` is 0, `|R_00|` is used).
#[allow(clippy::too_many_arguments)]
pub(crate) fn qr_pivot(
    a: &mut [f64],
    m: usize,
    n: usize,
    tau: &mut [f64],
    perm: &mut [usize],
    norms: &mut [f64],
    tol: f64,
    scale: f64,
) -> usize {
    let a = &mut a[..m * n];
    let perm = &mut perm[..n];
    let norms = &mut norms[..n];
    for (j, (col, (p, nr))) in a
        .chunks_exact(m)
        .zip(perm.iter_mut().zip(norms.iter_mut()))
        .enumerate()
    {
        *p = j;
        *nr = col.iter().map(|x| x * x).sum::<f64>();
    }
    let kmax = m.min(n);
    let tau = &mut tau[..kmax];
    let mut scale = scale;
    for k in 0..kmax {
        // Pivot: the remaining column of largest norm (recomputed exactly
        // below the diagonal at every step, not downdated).
        let mut best = k;
        let mut bn = norms[k];
        for (j, &v) in norms.iter().enumerate().skip(k + 1) {
            if v > bn {
                bn = v;
                best = j;
            }
        }
        let bn = bn.max(0.0).sqrt();
        if k == 0 && scale == 0.0 {
            scale = bn;
        }
        if bn <= tol * scale || bn == 0.0 {
            return k;
        }
        let (head, tail) = a.split_at_mut((k + 1) * m);
        if best != k {
            let other = &mut tail[(best - k - 1) * m..(best - k) * m];
            head[k * m..].swap_with_slice(other);
            perm.swap(k, best);
            norms.swap(k, best);
        }
        // Householder reflector for column k, rows k..m.
        let vk = &mut head[k * m + k..];
        let x0 = vk[0];
        let alpha = if x0 >= 0.0 { -bn } else { bn };
        let v0 = x0 - alpha;
        vk[0] = alpha;
        if v0 == 0.0 {
            tau[k] = 0.0;
            continue;
        }
        let inv = 1.0 / v0;
        let v = &mut vk[1..];
        for x in v.iter_mut() {
            *x *= inv;
        }
        let t = -v0 / alpha;
        tau[k] = t;
        let v = &*v;
        // Apply to the remaining columns, a_j -= t v (vᵀ a_j), and take the
        // norms of what remains below row k on the way.
        for (col, nr) in tail.chunks_exact_mut(m).zip(&mut norms[k + 1..]) {
            let col = &mut col[k..];
            let (ck, rest) = col.split_at_mut(1);
            let rest = &mut rest[..v.len()];
            let mut dot = ck[0];
            for (x, vi) in rest.iter().zip(v) {
                dot += x * vi;
            }
            let f = t * dot;
            ck[0] -= f;
            let mut nrm = 0.0;
            for (x, vi) in rest.iter_mut().zip(v) {
                *x -= f * vi;
                nrm += *x * *x;
            }
            *nr = nrm;
        }
    }
    kmax
}

/// Applies reflector `k` of a factorised `a` (m rows) to `x`.
#[inline]
fn reflect(a: &[f64], m: usize, k: usize, t: f64, x: &mut [f64]) {
    let v = &a[k * m + k + 1..(k + 1) * m];
    let (x0, rest) = x[k..m].split_at_mut(1);
    let mut dot = x0[0];
    for (xi, vi) in rest.iter().zip(v) {
        dot += xi * vi;
    }
    let f = t * dot;
    x0[0] -= f;
    for (xi, vi) in rest.iter_mut().zip(v) {
        *xi -= f * vi;
    }
}

/// `x ← Qᵀ x` with the first `r` reflectors of a factorised `a` (m rows).
pub(crate) fn apply_qt(a: &[f64], m: usize, r: usize, tau: &[f64], x: &mut [f64]) {
    for (k, &t) in tau.iter().enumerate().take(r) {
        reflect(a, m, k, t, x);
    }
}

/// `x ← Q x` with the first `r` reflectors of a factorised `a` (m rows).
pub(crate) fn apply_q(a: &[f64], m: usize, r: usize, tau: &[f64], x: &mut [f64]) {
    for (k, &t) in tau.iter().enumerate().take(r).rev() {
        reflect(a, m, k, t, x);
    }
}

/// Solves `R[..r, ..r] s = rhs[..r]` (upper triangular, in `a`) in place.
pub(crate) fn solve_upper(a: &[f64], m: usize, r: usize, rhs: &mut [f64]) {
    for k in (0..r).rev() {
        let mut s = rhs[k];
        for j in k + 1..r {
            s -= a[j * m + k] * rhs[j];
        }
        rhs[k] = s / a[k * m + k];
    }
}

/// Solves `R[..r, ..r]ᵀ s = rhs[..r]` in place.
pub(crate) fn solve_upper_t(a: &[f64], m: usize, r: usize, rhs: &mut [f64]) {
    for k in 0..r {
        let mut s = rhs[k];
        for j in 0..k {
            s -= a[k * m + j] * rhs[j];
        }
        rhs[k] = s / a[k * m + k];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factorisation_reproduces_the_matrix_and_its_rank() {
        // 4 × 3 of rank 2 (third column = first + second).
        let cols = [
            [1.0, 2.0, 0.0, 1.0],
            [0.0, 1.0, 3.0, -1.0],
            [1.0, 3.0, 3.0, 0.0],
        ];
        let mut a: Vec<f64> = cols.iter().flatten().copied().collect();
        let orig = a.clone();
        let (mut tau, mut perm, mut nrm) = ([0.0; 3], [0usize; 3], [0.0; 3]);
        let r = qr_pivot(&mut a, 4, 3, &mut tau, &mut perm, &mut nrm, 1e-12, 0.0);
        assert_eq!(r, 2);
        // Q R e_j equals column perm[j] of the input for the first r columns.
        for j in 0..r {
            let mut x = [0.0; 4];
            for i in 0..=j {
                x[i] = a[j * 4 + i];
            }
            apply_q(&a, 4, r, &tau, &mut x);
            for i in 0..4 {
                assert!((x[i] - orig[perm[j] * 4 + i]).abs() < 1e-12);
            }
        }
        // Qᵀ Q = I on a vector.
        let mut y = [0.3, -1.0, 2.0, 0.5];
        let y0 = y;
        apply_qt(&a, 4, r, &tau, &mut y);
        apply_q(&a, 4, r, &tau, &mut y);
        for i in 0..4 {
            assert!((y[i] - y0[i]).abs() < 1e-12);
        }
    }
}
