//! Freshness at arrival, across machines.
//!
//! The two machines' monotonic clocks have nothing in common, so the age
//! of a sample is not a difference of `header.stamp_ns`. Every sample
//! carries the sending session's Zenoh timestamp, read from its hybrid
//! logical clock (HLC: physical time, NTP64, kept monotonic and pulled
//! forward by every timestamp received). The receiver compares it with its
//! own HLC at arrival. That age is the transport delay plus the offset of
//! the two machines' real-time clocks: exact between namespaces of one
//! machine, and as good as NTP/PTP keeps the clocks otherwise. A sample
//! from a clock ahead of ours is pulled into the future and is refused by
//! `future_ms`; a clock behind ours makes samples look older (safe: they
//! are dropped, not delivered late).

/// What arrival does with a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Deliver it; its age at arrival, ns.
    Fresh(u64),
    /// Older than `max_age`: drop and count; its age, ns.
    Stale(u64),
    /// Stamped later than now by more than the margin: drop and count; by
    /// how much, ns.
    Future(u64),
    /// No timestamp (a sender without timestamping): drop and count.
    Unstamped,
}

/// The freshness rule of one receiver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Freshness {
    /// Oldest age delivered, ns.
    pub max_age_ns: u64,
    /// How far in the future a stamp may be (clock offset), ns.
    pub future_ns: u64,
}

impl Freshness {
    /// Samples up to `max_age_ms` old, and up to `future_ms` ahead.
    pub fn new(max_age_ms: f64, future_ms: f64) -> Self {
        Freshness {
            max_age_ns: (max_age_ms.max(0.0) * 1e6) as u64,
            future_ns: (future_ms.max(0.0) * 1e6) as u64,
        }
    }

    /// The verdict on a sample stamped `sent_ns` (the sender's HLC, ns
    /// since the Unix epoch) arriving at `now_ns` (ours).
    pub fn decide(&self, sent_ns: Option<u64>, now_ns: u64) -> Verdict {
        let Some(sent) = sent_ns else {
            return Verdict::Unstamped;
        };
        if sent > now_ns {
            let ahead = sent - now_ns;
            return if ahead > self.future_ns {
                Verdict::Future(ahead)
            } else {
                Verdict::Fresh(0)
            };
        }
        let age = now_ns - sent;
        if age > self.max_age_ns {
            Verdict::Stale(age)
        } else {
            Verdict::Fresh(age)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn old_future_and_unstamped_samples_are_dropped() {
        let f = Freshness::new(500.0, 100.0);
        let now = 10_000_000_000;
        assert_eq!(f.decide(Some(now - 1_000), now), Verdict::Fresh(1_000));
        assert_eq!(
            f.decide(Some(now - 500_000_000), now),
            Verdict::Fresh(500_000_000)
        );
        assert_eq!(
            f.decide(Some(now - 500_000_001), now),
            Verdict::Stale(500_000_001)
        );
        // The 3 s backlog of a link cut.
        assert!(matches!(
            f.decide(Some(now - 3_000_000_000), now),
            Verdict::Stale(_)
        ));
        assert_eq!(f.decide(Some(now + 50_000_000), now), Verdict::Fresh(0));
        assert_eq!(
            f.decide(Some(now + 150_000_000), now),
            Verdict::Future(150_000_000)
        );
        assert_eq!(f.decide(None, now), Verdict::Unstamped);
    }
}
