//! Reopening a bus device that went away (a USB-serial or CAN adapter
//! unplugged): attempts with a doubling delay, and a deadline after which
//! the driver gives up and exits non-zero so that systemd restarts it.

/// First delay between reopen attempts: 100 ms.
pub const FIRST_DELAY_NS: u64 = 100_000_000;
/// Longest delay between reopen attempts: 2 s.
pub const MAX_DELAY_NS: u64 = 2_000_000_000;

/// Reopen attempts of one device loss.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Backoff {
    lost_ns: u64,
    next_ns: u64,
    delay_ns: u64,
    give_up_after_ns: u64,
    attempts: u64,
}

/// What to do at a cycle while the device is gone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Wait for the next attempt.
    Wait,
    /// Try to reopen now.
    Attempt,
    /// Gone for longer than allowed: exit non-zero.
    GiveUp,
}

impl Backoff {
    /// A device lost at `lost_ns`; the driver gives up `give_up_after_ns`
    /// later. The first attempt is due one [`FIRST_DELAY_NS`] after the loss.
    pub fn new(lost_ns: u64, give_up_after_ns: u64) -> Self {
        Self {
            lost_ns,
            next_ns: lost_ns.saturating_add(FIRST_DELAY_NS),
            delay_ns: FIRST_DELAY_NS,
            give_up_after_ns,
            attempts: 0,
        }
    }

    /// What to do at `now_ns`. An attempt doubles the next delay (up to
    /// [`MAX_DELAY_NS`]).
    pub fn step(&mut self, now_ns: u64) -> Step {
        if now_ns.saturating_sub(self.lost_ns) >= self.give_up_after_ns {
            return Step::GiveUp;
        }
        if now_ns < self.next_ns {
            return Step::Wait;
        }
        self.attempts += 1;
        self.next_ns = now_ns.saturating_add(self.delay_ns);
        self.delay_ns = self.delay_ns.saturating_mul(2).min(MAX_DELAY_NS);
        Step::Attempt
    }

    /// Attempts made so far.
    pub fn attempts(&self) -> u64 {
        self.attempts
    }

    /// Time gone at `now_ns`, ns.
    pub fn gone_ns(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.lost_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn attempts_double_up_to_the_cap_and_give_up_at_the_deadline() {
        let mut b = Backoff::new(1000 * MS, 5000 * MS);
        assert_eq!(b.step(1050 * MS), Step::Wait);
        let mut at = Vec::new();
        for t in (1000..6100).step_by(10) {
            match b.step(t * MS) {
                Step::Attempt => at.push(t - 1000),
                Step::GiveUp => {
                    assert_eq!(t, 6000);
                    break;
                }
                Step::Wait => {}
            }
        }
        // 100 ms, then +100, +200, +400, +800, +1600; the next (+2000,
        // capped) would be past the deadline.
        assert_eq!(at, [100, 200, 400, 800, 1600, 3200]);
        assert_eq!(b.attempts(), 6);
        assert_eq!(b.step(7000 * MS), Step::GiveUp);
    }
}
