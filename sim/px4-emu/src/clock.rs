//! Time sources for the emulated autopilot: the wall clock, or any other
//! monotonic clock such as the simulator's sim clock (which may run faster
//! than real time).

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// A monotonic time source in nanoseconds (the origin is arbitrary but fixed).
pub trait Clock: Send + Sync {
    /// The current time, ns.
    fn now_ns(&self) -> u64;
}

impl<F: Fn() -> u64 + Send + Sync> Clock for F {
    fn now_ns(&self) -> u64 {
        self()
    }
}

/// The monotonic wall clock, counted from when this value was made.
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    origin: Instant,
}

impl WallClock {
    /// A clock starting at zero now.
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
        }
    }
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for WallClock {
    fn now_ns(&self) -> u64 {
        u64::try_from(self.origin.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }
}

/// A clock set from outside, e.g. by a simulator stepping its sim time.
#[derive(Debug, Default)]
pub struct ManualClock {
    now_ns: AtomicU64,
}

impl ManualClock {
    /// A clock at `start_ns`.
    pub fn new(start_ns: u64) -> Self {
        Self {
            now_ns: AtomicU64::new(start_ns),
        }
    }

    /// Sets the time; a time earlier than the current one is ignored (the clock is monotonic).
    pub fn set_ns(&self, now_ns: u64) {
        self.now_ns.fetch_max(now_ns, Ordering::Relaxed);
    }

    /// Moves the time forward by `dt_ns`.
    pub fn advance_ns(&self, dt_ns: u64) {
        self.now_ns.fetch_add(dt_ns, Ordering::Relaxed);
    }
}

impl Clock for ManualClock {
    fn now_ns(&self) -> u64 {
        self.now_ns.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn manual_clock_is_monotonic() {
        let c = ManualClock::new(10);
        c.advance_ns(5);
        assert_eq!(c.now_ns(), 15);
        c.set_ns(3);
        assert_eq!(c.now_ns(), 15);
        c.set_ns(40);
        assert_eq!(c.now_ns(), 40);
    }

    #[test]
    fn closures_and_wall_clock() {
        let f = || 42_u64;
        assert_eq!(Clock::now_ns(&f), 42);
        let w = WallClock::new();
        let a = w.now_ns();
        let b = w.now_ns();
        assert!(b >= a);
    }
}
