//! Shared helpers of the integration tests: a seeded generator and finite differences.
#![allow(dead_code)]

/// A small seeded generator (SplitMix64), so the tests are reproducible.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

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
