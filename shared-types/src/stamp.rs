//! The one rule every subscriber applies to a message's `stamp_ns`.
//!
//! Every stamp is the stack clock: `CLOCK_MONOTONIC` on the vehicle, the sim
//! clock in SITL. A receiver compares a stamp with its own reading of that
//! clock: older than the input's budget is stale, later than
//! [`FUTURE_MARGIN_NS`] ahead is invalid (a wall-clock stamp, a clock from
//! another machine, a corrupted or hostile publisher). Neither kind of
//! sample may drive an actuator, and a future stamp must never become the
//! "latest" sample that later, correct samples are compared against.
//!
//! ```
//! use uam_msgs::stamp::{check, Stamp, FUTURE_MARGIN_NS};
//! assert_eq!(check(1_000, 1_500, 1_000), Stamp::Fresh { age_ns: 500 });
//! assert_eq!(check(1_000, 5_000, 1_000), Stamp::Stale { age_ns: 4_000 });
//! let ahead = 10_000_000_000;
//! assert_eq!(check(ahead, 0, 1_000), Stamp::Future { ahead_ns: ahead });
//! assert!(matches!(check(FUTURE_MARGIN_NS, 0, 1_000), Stamp::Fresh { age_ns: 0 }));
//! ```

/// How far ahead of the receiver's clock a stamp may be and still count as
/// now, ns. It covers a sim-clock tick read at different instants by two
/// processes and a few scheduling delays; 20 ms is far below anything that
/// moves the vehicle and far above the 1 ms tick.
pub const FUTURE_MARGIN_NS: u64 = 20_000_000;

/// What a stamp is, seen from the receiver's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stamp {
    /// Within the budget; a stamp up to [`FUTURE_MARGIN_NS`] ahead has age 0.
    Fresh {
        /// Receiver's now minus the stamp, ns (0 when the stamp is ahead).
        age_ns: u64,
    },
    /// Older than the budget.
    Stale {
        /// Receiver's now minus the stamp, ns.
        age_ns: u64,
    },
    /// Later than the margin allows: invalid.
    Future {
        /// The stamp minus the receiver's now, ns.
        ahead_ns: u64,
    },
}

impl Stamp {
    /// True for [`Stamp::Fresh`].
    pub fn is_fresh(&self) -> bool {
        matches!(self, Stamp::Fresh { .. })
    }

    /// True for [`Stamp::Future`].
    pub fn is_future(&self) -> bool {
        matches!(self, Stamp::Future { .. })
    }
}

/// Classifies `stamp_ns` against the receiver's `now_ns` with the input's
/// staleness budget `max_age_ns`.
pub fn check(stamp_ns: u64, now_ns: u64, max_age_ns: u64) -> Stamp {
    if stamp_ns > now_ns {
        let ahead_ns = stamp_ns - now_ns;
        if ahead_ns > FUTURE_MARGIN_NS {
            Stamp::Future { ahead_ns }
        } else {
            Stamp::Fresh { age_ns: 0 }
        }
    } else {
        let age_ns = now_ns - stamp_ns;
        if age_ns > max_age_ns {
            Stamp::Stale { age_ns }
        } else {
            Stamp::Fresh { age_ns }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stamp_just_past_the_budget_is_stale_and_one_at_it_is_fresh() {
        assert_eq!(check(0, 100, 100), Stamp::Fresh { age_ns: 100 });
        assert_eq!(check(0, 101, 100), Stamp::Stale { age_ns: 101 });
    }

    #[test]
    fn a_stamp_just_past_the_future_margin_is_invalid() {
        let now = 1_000_000_000;
        assert!(check(now + FUTURE_MARGIN_NS, now, 0).is_fresh());
        assert_eq!(
            check(now + FUTURE_MARGIN_NS + 1, now, u64::MAX),
            Stamp::Future {
                ahead_ns: FUTURE_MARGIN_NS + 1
            }
        );
    }
}
