//! Small statistics helpers shared by the tools: quantiles, summaries and a sliding window.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};

/// A number unique within this process (for names of temporary resources).
pub fn unique() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

/// The `q`-quantile (0..=1) of sorted values, nearest rank (0 when empty).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = (q * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// The `q`-quantile (0..=1) of `values` in any order, nearest rank, over
/// the finite values only (0 when none is finite).
pub fn quantile_of(mut values: Vec<f64>, q: f64) -> f64 {
    values.retain(|x| x.is_finite());
    values.sort_by(f64::total_cmp);
    quantile(&values, q)
}

/// p50, p99 and maximum of a set of values, with their count.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum.
    pub max: f64,
    /// Number of values.
    pub count: usize,
}

impl Summary {
    /// The summary of `values` (in any order).
    pub fn of(values: &mut [f64]) -> Self {
        values.sort_by(f64::total_cmp);
        Summary {
            p50: quantile(values, 0.5),
            p99: quantile(values, 0.99),
            max: values.last().copied().unwrap_or(0.0),
            count: values.len(),
        }
    }

    /// `{"p50_us", "p99_us", "max_us", "count"}` for values in µs.
    pub fn json_us(&self) -> serde_json::Value {
        serde_json::json!({
            "p50_us": self.p50, "p99_us": self.p99, "max_us": self.max, "count": self.count,
        })
    }
}

/// Values with a time, kept for a sliding window.
#[derive(Debug, Clone, Default)]
pub struct Window {
    items: VecDeque<(u64, f64)>,
}

impl Window {
    /// Adds `value` observed at time `t_ns`.
    pub fn push(&mut self, t_ns: u64, value: f64) {
        self.items.push_back((t_ns, value));
    }

    /// Drops values observed before `cutoff_ns`.
    pub fn prune(&mut self, cutoff_ns: u64) {
        while self.items.front().is_some_and(|(t, _)| *t < cutoff_ns) {
            self.items.pop_front();
        }
    }

    /// Number of values held.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// True when no value is held.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Summary of the values held.
    pub fn summary(&self) -> Summary {
        let mut v: Vec<f64> = self.items.iter().map(|(_, x)| *x).collect();
        Summary::of(&mut v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_of_skips_non_finite_values() {
        let v = vec![3.0, f64::NAN, 1.0, f64::INFINITY, 2.0];
        assert_eq!(quantile_of(v.clone(), 0.5), 2.0);
        assert_eq!(quantile_of(v, 1.0), 3.0);
        assert_eq!(quantile_of(vec![f64::NAN], 0.5), 0.0);
    }

    #[test]
    fn nearest_rank_quantiles() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), 50.0);
        assert_eq!(quantile(&v, 0.99), 99.0);
        assert_eq!(quantile(&v, 1.0), 100.0);
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&[], 0.5), 0.0);
    }

    #[test]
    fn window_prunes_old_values() {
        let mut w = Window::default();
        for i in 0..10u64 {
            w.push(i * 100, i as f64);
        }
        w.prune(500);
        let s = w.summary();
        assert_eq!(s.count, 5);
        assert_eq!(s.max, 9.0);
        assert_eq!(s.p50, 7.0);
    }
}
