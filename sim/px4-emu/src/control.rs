//! The emulated autopilot's outer loops: from a trajectory setpoint (or an
//! AUTO mode's target) to the velocity and yaw rate the plant follows.
//!
//! As PX4's multicopter position controller (`PositionControl.cpp`,
//! `_positionControl`): per axis, a position error times `MPC_XY_P` /
//! `MPC_Z_P` plus the velocity setpoint as feed-forward; the horizontal
//! velocity limited to `MPC_XY_VEL_MAX`, the vertical to `MPC_Z_VEL_MAX_UP`
//! upwards and `MPC_Z_VEL_MAX_DN` downwards (velocity setpoints too). The
//! heading as PX4's attitude controller: the yaw error times `MC_YAW_P` plus
//! the yaw-rate feed-forward, limited to `MC_YAWRATE_MAX`.
//!
//! The plant is a velocity loop, so an acceleration setpoint on an axis
//! that has neither position nor velocity is integrated into a velocity
//! (from the vehicle's velocity when the acceleration setpoint starts);
//! acceleration feed-forward on an axis with a position or velocity is not
//! modelled.

use uam_kinematics::frames::wrap_angle;

use crate::setpoint::TrajectorySetpoint;

/// PX4's position-control parameters the emulator uses (PX4's defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionControlParams {
    /// `MPC_XY_P`, 1/s; 0.95.
    pub xy_p: f64,
    /// `MPC_Z_P`, 1/s; 1.0.
    pub z_p: f64,
    /// `MPC_XY_VEL_MAX`, m/s; 12.
    pub xy_vel_max_mps: f64,
    /// `MPC_Z_VEL_MAX_UP`, m/s; 3.
    pub z_vel_max_up_mps: f64,
    /// `MPC_Z_VEL_MAX_DN`, m/s; 1.5.
    pub z_vel_max_dn_mps: f64,
    /// `MC_YAW_P`, 1/s; 2.8.
    pub yaw_p: f64,
    /// `MC_YAWRATE_MAX`, rad/s; 200°/s.
    pub yaw_rate_max_radps: f64,
    /// `MPC_TKO_SPEED`, m/s; 1.5.
    pub takeoff_speed_mps: f64,
    /// `MPC_LAND_SPEED`, m/s; 0.7.
    pub land_speed_mps: f64,
    /// `MIS_TAKEOFF_ALT`, m above home; 2.5.
    pub takeoff_alt_m: f64,
}

impl Default for PositionControlParams {
    fn default() -> Self {
        Self {
            xy_p: 0.95,
            z_p: 1.0,
            xy_vel_max_mps: 12.0,
            z_vel_max_up_mps: 3.0,
            z_vel_max_dn_mps: 1.5,
            yaw_p: 2.8,
            yaw_rate_max_radps: 200f64.to_radians(),
            takeoff_speed_mps: 1.5,
            land_speed_mps: 0.7,
            takeoff_alt_m: 2.5,
        }
    }
}

/// The vehicle state the loops close on, NED.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NedState {
    /// Position, m.
    pub position_m: [f64; 3],
    /// Velocity, m/s.
    pub velocity_mps: [f64; 3],
    /// Heading, rad.
    pub yaw_rad: f64,
}

/// A velocity and yaw-rate command, NED.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NedCommand {
    /// Velocity, m/s.
    pub velocity_mps: [f64; 3],
    /// Yaw rate about down, rad/s.
    pub yaw_rate_radps: f64,
}

impl PositionControlParams {
    /// The velocity limits applied to `v` (NED): horizontal norm, then up and down.
    pub fn limit(&self, v: [f64; 3]) -> [f64; 3] {
        let n = v[0].hypot(v[1]);
        let s = if n > self.xy_vel_max_mps {
            self.xy_vel_max_mps / n
        } else {
            1.0
        };
        [
            v[0] * s,
            v[1] * s,
            v[2].clamp(-self.z_vel_max_up_mps, self.z_vel_max_dn_mps),
        ]
    }

    /// The yaw rate that turns `yaw` toward `yaw_sp` (if any) with `ff`
    /// added, within `MC_YAWRATE_MAX`.
    pub fn yaw_rate(&self, yaw: f64, yaw_sp: Option<f64>, ff: Option<f64>) -> f64 {
        let p = yaw_sp.map_or(0.0, |sp| self.yaw_p * wrap_angle(sp - yaw));
        (p + ff.unwrap_or(0.0)).clamp(-self.yaw_rate_max_radps, self.yaw_rate_max_radps)
    }

    /// The command for a trajectory setpoint; `integrated` is the velocity
    /// integrated from acceleration setpoints (used on axes with only an
    /// acceleration).
    pub fn track(&self, sp: &TrajectorySetpoint, s: &NedState, integrated: [f64; 3]) -> NedCommand {
        let gains = [self.xy_p, self.xy_p, self.z_p];
        let mut v = [0.0; 3];
        for i in 0..3 {
            v[i] = match (sp.position_ned_m[i], sp.velocity_ned_mps[i]) {
                (Some(p), ff) => gains[i] * (p - s.position_m[i]) + ff.unwrap_or(0.0),
                (None, Some(vel)) => vel,
                (None, None) if sp.acceleration_ned_mps2[i].is_some() => integrated[i],
                // PX4 rejects an axis with nothing to control and fails safe
                // to a hover: no motion on it.
                (None, None) => 0.0,
            };
        }
        NedCommand {
            velocity_mps: self.limit(v),
            yaw_rate_radps: self.yaw_rate(s.yaw_rad, sp.yaw_rad, sp.yaw_rate_radps),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_error_feed_forward_and_limits() {
        let p = PositionControlParams::default();
        let sp = TrajectorySetpoint {
            position_ned_m: [Some(10.0), None, Some(-5.0)],
            velocity_ned_mps: [Some(0.5), Some(-1.0), None],
            yaw_rad: Some(0.5),
            ..TrajectorySetpoint::default()
        };
        let c = p.track(&sp, &NedState::default(), [0.0; 3]);
        // 0.95 · 10 + 0.5 north, −1 east (velocity only), up limited to 3 m/s.
        assert!((c.velocity_mps[0] - 10.0).abs() < 1e-9);
        assert!((c.velocity_mps[1] + 1.0).abs() < 1e-9);
        assert!((c.velocity_mps[2] + 3.0).abs() < 1e-9);
        assert!((c.yaw_rate_radps - 1.4).abs() < 1e-9);
        // Far away: the horizontal norm is cut to MPC_XY_VEL_MAX, descent to 1.5 m/s.
        let far = TrajectorySetpoint {
            position_ned_m: [Some(100.0), Some(100.0), Some(100.0)],
            ..TrajectorySetpoint::default()
        };
        let c = p.track(&far, &NedState::default(), [0.0; 3]);
        assert!((c.velocity_mps[0].hypot(c.velocity_mps[1]) - 12.0).abs() < 1e-9);
        assert!((c.velocity_mps[2] - 1.5).abs() < 1e-9);
        assert_eq!(c.yaw_rate_radps, 0.0, "no yaw, no yaw rate: hold heading");
    }
}
