//! What a stopping driver does with the servos.
//!
//! Whatever ends the loop (SIGTERM from `systemctl stop` or `restart`, a
//! sibling dying under `uam launch`, an IPC wait error, a lost device), the
//! driver holds: it leaves every servo powered at its last goal. It
//! releases them (Dynamixel torque off, AK exit MIT mode) only when the
//! autopilot reported disarmed within the last [`DISARMED_FRESH_NS`], or
//! when an operator asked for it (`--release-on-stop`, for the bench).

use uam_msgs::AutopilotState;
use uam_msgs::stamp;

/// How recent the autopilot's "disarmed" must be for a stop to release: 1 s.
pub const DISARMED_FRESH_NS: u64 = 1_000_000_000;

/// The decision at a stop, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Release {
    /// Release the servos: the operator asked for it.
    Operator,
    /// Release the servos: the autopilot reported disarmed, recently.
    Disarmed,
    /// Hold: no recent autopilot state (none, stale, future-stamped, or
    /// its heartbeat lost).
    HoldNoAutopilot,
    /// Hold: the autopilot reports armed.
    HoldArmed,
}

impl Release {
    /// True when the servos are to be released.
    pub fn releases(self) -> bool {
        matches!(self, Release::Operator | Release::Disarmed)
    }

    /// For the log.
    pub fn reason(self) -> &'static str {
        match self {
            Release::Operator => "released: operator asked (--release-on-stop)",
            Release::Disarmed => "released: the autopilot reports disarmed",
            Release::HoldNoAutopilot => {
                "holding position, torque on: no recent autopilot state says disarmed"
            }
            Release::HoldArmed => "holding position, torque on: the autopilot reports armed",
        }
    }
}

/// The decision for a stop at `now_ns` (service clock), given the last
/// `autopilot/state` received and the operator's `--release-on-stop`.
pub fn on_stop(release_on_stop: bool, autopilot: Option<&AutopilotState>, now_ns: u64) -> Release {
    if release_on_stop {
        return Release::Operator;
    }
    let Some(a) = autopilot else {
        return Release::HoldNoAutopilot;
    };
    if !stamp::check(a.header.stamp_ns, now_ns, DISARMED_FRESH_NS).is_fresh() || a.heartbeat_ok == 0
    {
        return Release::HoldNoAutopilot;
    }
    if a.armed != 0 {
        Release::HoldArmed
    } else {
        Release::Disarmed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    fn ap(stamp_ns: u64, armed: bool, heartbeat: bool) -> AutopilotState {
        let mut a = AutopilotState {
            armed: u64::from(armed),
            heartbeat_ok: u64::from(heartbeat),
            ..Default::default()
        };
        a.header.stamp_ns = stamp_ns;
        a
    }

    #[test]
    fn a_stop_holds_unless_disarmed_recently_or_asked() {
        let now = 100 * S;
        assert_eq!(on_stop(false, None, now), Release::HoldNoAutopilot);
        assert_eq!(
            on_stop(false, Some(&ap(now - S / 2, true, true)), now),
            Release::HoldArmed
        );
        assert_eq!(
            on_stop(false, Some(&ap(now - S / 2, false, true)), now),
            Release::Disarmed
        );
        // Disarmed, but longer ago than a second: it may have armed since.
        assert_eq!(
            on_stop(false, Some(&ap(now - 2 * S, false, true)), now),
            Release::HoldNoAutopilot
        );
        // The bridge lost the autopilot: its armed flag is not news.
        assert_eq!(
            on_stop(false, Some(&ap(now, false, false)), now),
            Release::HoldNoAutopilot
        );
        // A stamp from the future is invalid, not fresh.
        assert_eq!(
            on_stop(false, Some(&ap(now + 10 * S, false, true)), now),
            Release::HoldNoAutopilot
        );
        assert_eq!(on_stop(true, None, now), Release::Operator);
        assert!(Release::Operator.releases() && Release::Disarmed.releases());
        assert!(!Release::HoldArmed.releases() && !Release::HoldNoAutopilot.releases());
    }
}
