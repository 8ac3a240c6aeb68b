//! Shared helpers of the integration tests: a seeded generator and finite differences.
#![allow(dead_code)]

pub use uam_test_support::TestRng;

/// Central difference of `f` at `x` along coordinate `i` with step `h`.
pub fn central_diff<F: Fn(&[f64]) -> Vec<f64>>(f: &F, x: &[f64], i: usize, h: f64) -> Vec<f64> {
    let mut xp = x.to_vec();
    let mut xm = x.to_vec();
    xp[i] += h;
    xm[i] -= h;
    let fp = f(&xp);
    let fm = f(&xm);
    fp.iter()
        .zip(&fm)
        .map(|(a, b)| (a - b) / (2.0 * h))
        .collect()
}

/// Like [`central_diff`] but the outputs listed in `angle_rows` are differenced
/// with angle wrapping.
pub fn central_diff_wrapped<F: Fn(&[f64]) -> Vec<f64>>(
    f: &F,
    x: &[f64],
    i: usize,
    h: f64,
    angle_rows: &[usize],
) -> Vec<f64> {
    let mut xp = x.to_vec();
    let mut xm = x.to_vec();
    xp[i] += h;
    xm[i] -= h;
    let fp = f(&xp);
    let fm = f(&xm);
    fp.iter()
        .zip(&fm)
        .enumerate()
        .map(|(r, (a, b))| {
            let d = if angle_rows.contains(&r) {
                uam_kinematics::frames::wrap_angle(a - b)
            } else {
                a - b
            };
            d / (2.0 * h)
        })
        .collect()
}
