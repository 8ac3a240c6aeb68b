//! The physical envelope: fixed limits no configuration widens.
//!
//! Configuration validation refuses an airframe value beyond these
//! limits (naming the key and the limit), and the drivers that reach an
//! actuator clamp to them again whatever their airframe says: the MAVLink
//! bridge clamps every setpoint to `min(airframe bound, envelope)` before it
//! goes to PX4, and the arm driver clamps joint rates and goal positions the
//! same way. The values fit a small indoor aerial manipulator (a quadrotor
//! of about 1.5 kg with a 4-DoF arm of about 0.4 m reach, flown in a
//! motion-capture volume a few metres across); a larger vehicle is a change
//! of this file, reviewed as such, not of an airframe.
//!
//! `docs/safety.md` ("Envelopes") lists each limit with its key and the
//! process that enforces it.
//!
//! ```
//! use uam_msgs::envelope;
//! assert_eq!(envelope::BODY_HORIZONTAL_VELOCITY_MPS.clamp(30.0), 1.0);
//! assert!(!envelope::MOCAP_TIMEOUT_MS.contains(1e9));
//! assert_eq!(envelope::MOCAP_TIMEOUT_MS.to_string(), "[0, 250] ms");
//! ```

use core::fmt;

/// A closed range `[min, max]` in `unit`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// Lowest value allowed.
    pub min: f64,
    /// Highest value allowed.
    pub max: f64,
    /// The unit, as written in messages (`m/s`, `ms`, `Hz`).
    pub unit: &'static str,
}

impl Limit {
    /// `[min, max]` in `unit`.
    pub const fn new(min: f64, max: f64, unit: &'static str) -> Self {
        Limit { min, max, unit }
    }

    /// `[-magnitude, magnitude]` in `unit`.
    pub const fn symmetric(magnitude: f64, unit: &'static str) -> Self {
        Limit {
            min: -magnitude,
            max: magnitude,
            unit,
        }
    }

    /// `v` is finite and within the limit.
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite() && self.min <= v && v <= self.max
    }

    /// `v` clamped into the limit (a NaN stays NaN: callers reject
    /// non-finite values before).
    pub fn clamp(&self, v: f64) -> f64 {
        v.clamp(self.min, self.max)
    }

    /// The bounds `[lo, hi]` narrowed to the limit: each bound clamped
    /// into it, so the result stays ordered whenever `lo <= hi`, and a
    /// range wholly outside the limit collapses onto its nearest end.
    pub fn narrow(&self, bounds: [f64; 2]) -> [f64; 2] {
        [self.clamp(bounds[0]), self.clamp(bounds[1])]
    }
}

impl fmt::Display for Limit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}, {}] {}", self.min, self.max, self.unit)
    }
}

/// Body velocity per horizontal world axis (x east, y north), m/s
/// (`body.velocity_mps[0]`, `[1]`). PX4 flies the last setpoint for
/// `COM_OF_LOSS_T` (1 s) after the stream stops: at 1 m/s that is 1 m of
/// travel before its failsafe, which a room-sized mocap volume can take.
/// The paper's bounds are 0.5 m/s.
pub const BODY_HORIZONTAL_VELOCITY_MPS: Limit = Limit::symmetric(1.0, "m/s");

/// Body velocity along the vertical world axis (z up), m/s
/// (`body.velocity_mps[2]`). The arm hangs below the body, a few tens of
/// centimetres above the floor or the target: 0.5 m/s is 0.5 m in
/// `COM_OF_LOSS_T`. The paper's bounds are 0.2 m/s.
pub const BODY_VERTICAL_VELOCITY_MPS: Limit = Limit::symmetric(0.5, "m/s");

/// Body yaw rate, rad/s (`body.yaw_rate_radps`). At 1 rad/s the arm's tip
/// (about 0.45 m from the yaw axis) sweeps at 0.45 m/s, within the
/// horizontal limit. The paper's bounds are 0.4 rad/s.
pub const BODY_YAW_RATE_RADPS: Limit = Limit::symmetric(1.0, "rad/s");

/// The envelope of the body velocity along world axis `axis` (0 x, 1 y,
/// 2 z): [`BODY_HORIZONTAL_VELOCITY_MPS`] or [`BODY_VERTICAL_VELOCITY_MPS`].
pub const fn body_velocity_mps(axis: usize) -> Limit {
    if axis < 2 {
        BODY_HORIZONTAL_VELOCITY_MPS
    } else {
        BODY_VERTICAL_VELOCITY_MPS
    }
}

/// Joint velocity, rad/s (`arm.joints[i].velocity_radps`). 2 rad/s moves
/// the tip of a 0.4 m arm at 0.8 m/s relative to the body, fast enough
/// to reach for a moving target, below what the arm's small servos do
/// unloaded (the simulator models 5 rad/s). The paper's bounds are at
/// most 0.45 rad/s.
pub const JOINT_VELOCITY_RADPS: Limit = Limit::symmetric(2.0, "rad/s");

/// Joint position, rad (`arm.joints[i].limit_rad`). One half-turn either
/// way of the servo's zero: the arm's cables and links do not allow more,
/// and a Dynamixel in position mode covers one turn. The paper's limits
/// are at most 1.25 rad.
pub const JOINT_POSITION_RAD: Limit = Limit::symmetric(core::f64::consts::PI, "rad");

/// Motion-capture rate, Hz (`rates.mocap_hz`). PX4's EKF2 wants external
/// vision at 30 Hz or more; above 1 kHz no camera system of this size
/// delivers, and the stack's hops are not sized for it.
pub const MOCAP_RATE_HZ: Limit = Limit::new(30.0, 1000.0, "Hz");

/// Joint-state rate, Hz (`rates.joint_state_hz`). At least two states
/// within the 100 ms joint-state timeout; at most the bus rate's limit.
pub const JOINT_STATE_RATE_HZ: Limit = Limit::new(20.0, 1000.0, "Hz");

/// Autopilot-state rate, Hz (`rates.autopilot_hz`). At least two states
/// within the 200 ms autopilot timeout; a MAVLink link carries no more
/// than a few hundred telemetry messages a second.
pub const AUTOPILOT_RATE_HZ: Limit = Limit::new(10.0, 500.0, "Hz");

/// Setpoint stream rate, Hz (`mavlink.setpoint_rate_hz`). PX4 needs a
/// steady stream (2 Hz at the least; 10 Hz here); more than 250 Hz only
/// loads the link.
pub const SETPOINT_RATE_HZ: Limit = Limit::new(10.0, 250.0, "Hz");

/// Mocap staleness, ms (`timeouts.mocap_ms`). The estimator predicts
/// through a gap with a constant-velocity model whose acceleration noise
/// is 2 m/s²: after 250 ms a predicted position may be off by
/// ½·2·0.25² ≈ 6 cm, three times the grasp tolerance. Longer, the planner
/// plans on a guess instead of holding.
pub const MOCAP_TIMEOUT_MS: Limit = Limit::new(0.0, 250.0, "ms");

/// Joint-state staleness, ms (`timeouts.joint_state_ms`). 25 bus cycles at
/// 100 Hz: beyond that the arm is not measured.
pub const JOINT_STATE_TIMEOUT_MS: Limit = Limit::new(0.0, 250.0, "ms");

/// Autopilot-state staleness, ms (`timeouts.autopilot_ms`). The planner
/// runs the mission only while PX4 is known armed and in OFFBOARD; a
/// pilot's switch must stop it within half a second.
pub const AUTOPILOT_TIMEOUT_MS: Limit = Limit::new(0.0, 500.0, "ms");

/// The estimator's state staleness at the planner, ms (`timeouts.state_ms`):
/// as for mocap.
pub const STATE_TIMEOUT_MS: Limit = Limit::new(0.0, 250.0, "ms");

/// Planner-reference staleness at the drivers, ms (`timeouts.reference_ms`).
/// A driver forwards a reference at most this long after its sample time:
/// 250 ms at the velocity limit is 0.25 m flown on an old command. The
/// bridge and the arm driver also hold at this age whatever the airframe
/// says.
pub const REFERENCE_TIMEOUT_MS: Limit = Limit::new(0.0, 250.0, "ms");

/// No reference for this long: the bridge stops streaming and PX4's
/// offboard-loss failsafe takes over, ms (`timeouts.no_reference_ms`). At
/// most twice `COM_OF_LOSS_T` (1 s): a dead planner is not hidden behind
/// zero setpoints for long. The bridge stops at this age whatever the
/// airframe says.
pub const NO_REFERENCE_TIMEOUT_MS: Limit = Limit::new(0.0, 2000.0, "ms");

/// The autopilot's heartbeat, ms (`timeouts.heartbeat_ms`): at most five
/// of PX4's 1 Hz heartbeats missed before the autopilot counts as lost.
pub const HEARTBEAT_TIMEOUT_MS: Limit = Limit::new(0.0, 5000.0, "ms");

/// A silent stack service counts as down after this long, ms
/// (`timeouts.service_health_ms`): the pilot's ground station learns of a
/// dead planner within 3 s.
pub const SERVICE_HEALTH_TIMEOUT_MS: Limit = Limit::new(0.0, 3000.0, "ms");

/// Level-1 task gain, 1/s (`planner.k1[i]`). With PX4's velocity loop
/// answering in about 0.15 s (the simulator's `velocity_tau_s`), a gain of
/// 5/s keeps `k·τ` below 1, where the loop stays well damped. The paper's
/// gains are at most 2/s.
pub const TASK_GAIN_K1: Limit = Limit::new(0.0, 5.0, "1/s");

/// Level-2 task gain, 1/s (`planner.k2`): as [`TASK_GAIN_K1`].
pub const TASK_GAIN_K2: Limit = Limit::new(0.0, 5.0, "1/s");

/// Level-3 task gain, 1/s (`planner.k3`): as [`TASK_GAIN_K1`].
pub const TASK_GAIN_K3: Limit = Limit::new(0.0, 5.0, "1/s");

/// Hard-limit gain (`planner.hard_limit_gain`): the fraction of a joint's
/// remaining range it may cover in one period; above 1 it would pass its
/// limit within one period.
pub const HARD_LIMIT_GAIN: Limit = Limit::new(0.0, 1.0, "");

/// Weight of the regularising level (`planner.regularization`). It pulls
/// every velocity towards zero; above 1 it outweighs the tasks it serves.
pub const REGULARIZATION: Limit = Limit::new(0.0, 1.0, "");

/// Control period the hard-limit bounds assume, s (`planner.period_s`).
/// Shorter than the planner's real period, the bounds let a joint pass its
/// limit; the fastest the stack plans is once per mocap sample (1 kHz), the
/// slowest that still follows a moving target 20 Hz.
pub const PLANNER_PERIOD_S: Limit = Limit::new(0.001, 0.05, "s");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn narrowing_keeps_bounds_ordered_and_inside() {
        let l = Limit::symmetric(1.0, "m/s");
        assert_eq!(l.narrow([-30.0, 30.0]), [-1.0, 1.0]);
        assert_eq!(l.narrow([-0.5, 0.2]), [-0.5, 0.2]);
        assert_eq!(l.narrow([2.0, 3.0]), [1.0, 1.0]);
        assert!(!l.contains(f64::NAN));
        assert!(l.contains(1.0) && l.contains(-1.0) && !l.contains(1.0 + 1e-12));
    }
}
