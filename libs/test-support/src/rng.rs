//! A seeded random generator with the draws the tests use.

use rand::rngs::StdRng;
use rand::{Rng, RngCore, SeedableRng};

/// A seeded generator (the workspace's `rand`), so that a test draws the
/// same values on every run.
#[derive(Debug, Clone)]
pub struct TestRng(StdRng);

impl TestRng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        TestRng(StdRng::seed_from_u64(seed))
    }

    /// The next raw 64-bit value.
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in `[lo, hi)` (`lo` when the two are equal).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.0.random::<f64>()
    }

    /// Uniform integer in `[lo, hi]`.
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        self.0.random_range(lo..=hi)
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.0.random::<f64>() < p
    }

    /// Gaussian with mean 0 and standard deviation `sigma` (Box–Muller).
    pub fn gauss(&mut self, sigma: f64) -> f64 {
        // In (0, 1]: the logarithm stays finite.
        let u1 = 1.0 - self.0.random::<f64>();
        let u2 = self.0.random::<f64>();
        sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_draws_the_same_stream_and_another_seed_another() {
        let draw = |seed| {
            let mut r = TestRng::new(seed);
            [r.next_u64(), r.next_u64()]
        };
        assert_eq!(draw(1), draw(1));
        assert_ne!(draw(1), draw(2));
    }

    #[test]
    fn draws_stay_in_their_ranges() {
        let mut r = TestRng::new(7);
        for _ in 0..10_000 {
            let u = r.uniform(-2.0, 3.0);
            assert!((-2.0..3.0).contains(&u), "{u}");
            let i = r.int(2, 4);
            assert!((2..=4).contains(&i), "{i}");
        }
        assert_eq!(r.uniform(1.5, 1.5), 1.5);
        assert!(!r.chance(0.0));
        assert!(r.chance(1.0));
    }

    #[test]
    fn gaussian_draws_have_the_asked_spread() {
        let mut r = TestRng::new(3);
        let v: Vec<f64> = (0..20_000).map(|_| r.gauss(2.0)).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
        assert!(mean.abs() < 0.05, "mean {mean}");
        assert!((sd - 2.0).abs() < 0.05, "sd {sd}");
        assert!(v.iter().all(|x| x.is_finite()));
    }
}
