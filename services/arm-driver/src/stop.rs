//! What a stopping driver does with the servos.
//!
//! Whatever ends the loop (SIGTERM from `systemctl stop` or `restart`, a
//! sibling dying under `uam launch`, an IPC wait error, a lost device), the
//! driver holds: it leaves every servo powered at its last goal. It
//! releases them (Dynamixel torque off, AK exit MIT mode) only when the
//! vehicle is known to be on the ground, or when an operator asked for it
//! (`--release-on-stop`, for the bench). On the ground means both of:
//!
//! - the last HEARTBEAT says disarmed and was itself received within
//!   [`DISARMED_FRESH_NS`] of the stop (the armed flag comes only from
//!   heartbeats, 1 Hz: the telemetry stamp of `autopilot/state` says nothing
//!   about it);
//! - PX4's landed state (EXTENDED_SYS_STATE) says on the ground and was
//!   received within [`DISARMED_FRESH_NS`] as well.
//!
//! A stamp in the future is not fresh. The bridge forwards only
//! authenticated frames when the link is signed, so a forged "disarmed"
//! alone never gets here, and a forged one that did would still meet PX4's
//! own landed state.

use uam_msgs::stamp;
use uam_msgs::{AutopilotState, LandedState};

/// How recent the autopilot's "disarmed" heartbeat and its landed state
/// must be, each by its own reception time, for a stop to release: 1.5 s
/// (one and a half heartbeat periods).
pub const DISARMED_FRESH_NS: u64 = 1_500_000_000;

/// The decision at a stop, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Release {
    /// Release the servos: the operator asked for it.
    Operator,
    /// Release the servos: a fresh heartbeat says disarmed and a fresh
    /// landed state says on the ground.
    OnGround,
    /// Hold: no autopilot state, or no heartbeat in it.
    HoldNoHeartbeat,
    /// Hold: the last heartbeat is older than [`DISARMED_FRESH_NS`] (or
    /// stamped in the future).
    HoldHeartbeatStale,
    /// Hold: the autopilot reports armed.
    HoldArmed,
    /// Hold: no landed state, an undefined one, or one older than
    /// [`DISARMED_FRESH_NS`] (or stamped in the future).
    HoldLandedUnknown,
    /// Hold: PX4 says the vehicle is not on the ground (in the air, taking
    /// off or landing).
    HoldNotOnGround(LandedState),
}

impl Release {
    /// True when the servos are to be released.
    pub fn releases(self) -> bool {
        matches!(self, Release::Operator | Release::OnGround)
    }

    /// For the log.
    pub fn reason(self) -> &'static str {
        match self {
            Release::Operator => "released: operator asked (--release-on-stop)",
            Release::OnGround => {
                "released: the autopilot reports disarmed and PX4's landed state on the ground"
            }
            Release::HoldNoHeartbeat => {
                "holding position, torque on: no autopilot heartbeat received"
            }
            Release::HoldHeartbeatStale => {
                "holding position, torque on: the last autopilot heartbeat is older than 1.5 s"
            }
            Release::HoldArmed => "holding position, torque on: the autopilot reports armed",
            Release::HoldLandedUnknown => {
                "holding position, torque on: PX4's landed state unknown or older than 1.5 s"
            }
            Release::HoldNotOnGround(LandedState::Takeoff) => {
                "holding position, torque on: PX4's landed state is takeoff"
            }
            Release::HoldNotOnGround(LandedState::Landing) => {
                "holding position, torque on: PX4's landed state is landing"
            }
            Release::HoldNotOnGround(_) => {
                "holding position, torque on: PX4's landed state is in air"
            }
        }
    }
}

fn fresh(rx_ns: u64, now_ns: u64) -> bool {
    stamp::check(rx_ns, now_ns, DISARMED_FRESH_NS).is_fresh()
}

/// The decision for a stop at `now_ns` (service clock), given the last
/// `autopilot/state` received and the operator's `--release-on-stop`.
pub fn on_stop(release_on_stop: bool, autopilot: Option<&AutopilotState>, now_ns: u64) -> Release {
    if release_on_stop {
        return Release::Operator;
    }
    let Some(a) = autopilot else {
        return Release::HoldNoHeartbeat;
    };
    if a.heartbeat_rx_ns == 0 {
        return Release::HoldNoHeartbeat;
    }
    if !fresh(a.heartbeat_rx_ns, now_ns) {
        return Release::HoldHeartbeatStale;
    }
    if a.armed != 0 {
        return Release::HoldArmed;
    }
    let landed = LandedState::from_u64(a.landed_state);
    if a.landed_rx_ns == 0 || landed == LandedState::Unknown || !fresh(a.landed_rx_ns, now_ns) {
        return Release::HoldLandedUnknown;
    }
    if landed != LandedState::OnGround {
        return Release::HoldNotOnGround(landed);
    }
    Release::OnGround
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;
    const NOW: u64 = 100 * S;

    /// Disarmed and on the ground, both received `age` before [`NOW`];
    /// the telemetry stamp is always fresh.
    fn ap(heartbeat_age_ns: u64, landed: LandedState, landed_age_ns: u64) -> AutopilotState {
        let mut a = AutopilotState {
            armed: 0,
            heartbeat_ok: 1,
            heartbeat_rx_ns: NOW - heartbeat_age_ns,
            landed_state: landed as u64,
            landed_rx_ns: NOW - landed_age_ns,
            ..Default::default()
        };
        a.header.stamp_ns = NOW;
        a
    }

    fn stop(a: &AutopilotState) -> Release {
        on_stop(false, Some(a), NOW)
    }

    #[test]
    fn a_fresh_disarmed_heartbeat_and_a_fresh_on_ground_release() {
        let a = ap(S, LandedState::OnGround, S / 5);
        assert_eq!(stop(&a), Release::OnGround);
        assert!(stop(&a).releases());
        // Just inside the window, each by its own time.
        let a = ap(DISARMED_FRESH_NS, LandedState::OnGround, DISARMED_FRESH_NS);
        assert_eq!(stop(&a), Release::OnGround);
    }

    #[test]
    fn no_autopilot_state_or_no_heartbeat_holds() {
        assert_eq!(on_stop(false, None, NOW), Release::HoldNoHeartbeat);
        let mut a = ap(0, LandedState::OnGround, 0);
        a.heartbeat_rx_ns = 0;
        assert_eq!(stop(&a), Release::HoldNoHeartbeat);
    }

    #[test]
    fn a_heartbeat_older_than_1_5_s_holds_however_fresh_the_telemetry() {
        // The forged or stale disarm: the telemetry stamp is now, the
        // heartbeat that said disarmed is 2 s old.
        let a = ap(2 * S, LandedState::OnGround, S / 5);
        assert_eq!(a.header.stamp_ns, NOW);
        assert_eq!(stop(&a), Release::HoldHeartbeatStale);
        let a = ap(DISARMED_FRESH_NS + 1, LandedState::OnGround, 0);
        assert_eq!(stop(&a), Release::HoldHeartbeatStale);
    }

    #[test]
    fn a_heartbeat_stamped_in_the_future_is_not_fresh() {
        let mut a = ap(0, LandedState::OnGround, 0);
        a.heartbeat_rx_ns = NOW + 10 * S;
        assert_eq!(stop(&a), Release::HoldHeartbeatStale);
    }

    #[test]
    fn an_armed_autopilot_holds() {
        let mut a = ap(S / 2, LandedState::OnGround, S / 5);
        a.armed = 1;
        assert_eq!(stop(&a), Release::HoldArmed);
    }

    #[test]
    fn an_unknown_stale_or_future_landed_state_holds() {
        // None received.
        let mut a = ap(S / 2, LandedState::Unknown, 0);
        a.landed_rx_ns = 0;
        assert_eq!(stop(&a), Release::HoldLandedUnknown);
        // MAV_LANDED_STATE_UNDEFINED, fresh.
        let a = ap(S / 2, LandedState::Unknown, S / 5);
        assert_eq!(stop(&a), Release::HoldLandedUnknown);
        // A number that names no state.
        let mut a = ap(S / 2, LandedState::OnGround, S / 5);
        a.landed_state = 77;
        assert_eq!(stop(&a), Release::HoldLandedUnknown);
        // On the ground, but 2 s ago.
        let a = ap(S / 2, LandedState::OnGround, 2 * S);
        assert_eq!(stop(&a), Release::HoldLandedUnknown);
        // Stamped in the future.
        let mut a = ap(S / 2, LandedState::OnGround, 0);
        a.landed_rx_ns = NOW + 10 * S;
        assert_eq!(stop(&a), Release::HoldLandedUnknown);
    }

    #[test]
    fn disarmed_in_the_air_taking_off_or_landing_holds() {
        // A forged "disarmed" while PX4 says the vehicle flies.
        for l in [
            LandedState::InAir,
            LandedState::Takeoff,
            LandedState::Landing,
        ] {
            let a = ap(S / 2, l, S / 5);
            assert_eq!(stop(&a), Release::HoldNotOnGround(l));
            assert!(!stop(&a).releases());
        }
    }

    #[test]
    fn the_operator_releases_whatever_the_autopilot() {
        assert_eq!(on_stop(true, None, NOW), Release::Operator);
        let mut a = ap(S / 2, LandedState::InAir, 0);
        a.armed = 1;
        assert_eq!(on_stop(true, Some(&a), NOW), Release::Operator);
    }

    #[test]
    fn every_hold_says_why_and_only_two_decisions_release() {
        let holds = [
            Release::HoldNoHeartbeat,
            Release::HoldHeartbeatStale,
            Release::HoldArmed,
            Release::HoldLandedUnknown,
            Release::HoldNotOnGround(LandedState::InAir),
            Release::HoldNotOnGround(LandedState::Takeoff),
            Release::HoldNotOnGround(LandedState::Landing),
        ];
        let mut reasons: Vec<&str> = holds.iter().map(|h| h.reason()).collect();
        assert!(holds.iter().all(|h| !h.releases()));
        assert!(
            reasons
                .iter()
                .all(|r| r.starts_with("holding position, torque on: "))
        );
        reasons.sort();
        reasons.dedup();
        assert_eq!(reasons.len(), holds.len());
        assert!(Release::Operator.releases() && Release::OnGround.releases());
    }
}
