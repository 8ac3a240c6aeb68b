//! SET_POSITION_TARGET_LOCAL_NED as PX4's MAVLink receiver takes it
//! (`MavlinkReceiver::handle_message_set_position_target_local_ned` in
//! `src/modules/mavlink/mavlink_receiver.cpp`, and the PX4 user guide's
//! "Offboard Mode", section "MAVLink Offboard Control", Copter/VTOL).
//!
//! - Every `type_mask` bit is honoured per field: a field whose ignore bit is
//!   set is "not controlled" (PX4 writes NaN into its `trajectory_setpoint`).
//!   So position, velocity and acceleration setpoints, each alone or
//!   combined (position with velocity and acceleration feed-forward), each
//!   with an absolute yaw, a yaw rate, both or neither, are all taken.
//! - Frames: `MAV_FRAME_LOCAL_NED` as is; `MAV_FRAME_BODY_NED` with the
//!   velocity and acceleration rotated from the body to the local frame by
//!   the vehicle's heading and the position ignored (a position in a
//!   body-fixed frame is ambiguous). Every other frame, among them
//!   `MAV_FRAME_LOCAL_OFFSET_NED` and `MAV_FRAME_BODY_OFFSET_NED`, is
//!   refused as "coordinate frame unsupported": the message is dropped and
//!   does not count as the offboard signal.
//! - A message that controls neither position, velocity nor acceleration
//!   (all ignored) is "invalid" and dropped; so is an acceleration flagged
//!   as a force (`POSITION_TARGET_TYPEMASK_FORCE_SET`), which PX4 does not
//!   support.
//! - Yaw and yaw rate are absolute (about the local down axis) in every
//!   frame, as PX4 copies them unrotated.
//!
//! Stricter than PX4: a used field that is not finite drops the whole
//! message (PX4 would take a NaN as "not controlled" and an infinity as a
//! value); a non-finite command never reaches the plant.

use uam_mavlink_link::mavlink::dialects::common::{
    MavFrame, PositionTargetTypemask as Mask, SET_POSITION_TARGET_LOCAL_NED_DATA,
};

/// A trajectory setpoint in the local NED frame, as PX4's receiver
/// publishes it: `None` is a field that is not controlled.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrajectorySetpoint {
    /// Position, NED, m, per axis.
    pub position_ned_m: [Option<f64>; 3],
    /// Velocity, NED, m/s, per axis (feed-forward when the axis has a position).
    pub velocity_ned_mps: [Option<f64>; 3],
    /// Acceleration, NED, m/s², per axis (feed-forward when the axis has a
    /// position or velocity).
    pub acceleration_ned_mps2: [Option<f64>; 3],
    /// Heading, rad (NED: 0 north, positive clockwise seen from above).
    pub yaw_rad: Option<f64>,
    /// Yaw rate about the down axis, rad/s (feed-forward with a yaw).
    pub yaw_rate_radps: Option<f64>,
}

impl TrajectorySetpoint {
    /// Whether any axis has a position (PX4's `offboard_control_mode.position`).
    pub fn has_position(&self) -> bool {
        self.position_ned_m.iter().any(Option::is_some)
    }

    /// Whether any axis has a velocity (`offboard_control_mode.velocity`).
    pub fn has_velocity(&self) -> bool {
        self.velocity_ned_mps.iter().any(Option::is_some)
    }

    /// Whether any axis has an acceleration (`offboard_control_mode.acceleration`).
    pub fn has_acceleration(&self) -> bool {
        self.acceleration_ned_mps2.iter().any(Option::is_some)
    }
}

/// Why a SET_POSITION_TARGET_LOCAL_NED was dropped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SetpointRejection {
    /// A frame other than `MAV_FRAME_LOCAL_NED` and `MAV_FRAME_BODY_NED`.
    UnsupportedFrame(MavFrame),
    /// The acceleration is flagged as a force.
    Force,
    /// Neither position, velocity nor acceleration is controlled.
    Empty,
    /// A used field is NaN or infinite.
    NotFinite,
}

fn used(mask: Mask, bit: Mask, v: f32) -> Option<f64> {
    (!mask.contains(bit)).then_some(f64::from(v))
}

/// The trajectory setpoint PX4 makes of `d`, given the vehicle's heading
/// (NED yaw, rad) for `MAV_FRAME_BODY_NED`.
pub fn parse_position_target(
    d: &SET_POSITION_TARGET_LOCAL_NED_DATA,
    heading_ned_rad: f64,
) -> Result<TrajectorySetpoint, SetpointRejection> {
    let m = d.type_mask;
    let pos = [
        used(m, Mask::POSITION_TARGET_TYPEMASK_X_IGNORE, d.x),
        used(m, Mask::POSITION_TARGET_TYPEMASK_Y_IGNORE, d.y),
        used(m, Mask::POSITION_TARGET_TYPEMASK_Z_IGNORE, d.z),
    ];
    let vel = [
        used(m, Mask::POSITION_TARGET_TYPEMASK_VX_IGNORE, d.vx),
        used(m, Mask::POSITION_TARGET_TYPEMASK_VY_IGNORE, d.vy),
        used(m, Mask::POSITION_TARGET_TYPEMASK_VZ_IGNORE, d.vz),
    ];
    let acc = [
        used(m, Mask::POSITION_TARGET_TYPEMASK_AX_IGNORE, d.afx),
        used(m, Mask::POSITION_TARGET_TYPEMASK_AY_IGNORE, d.afy),
        used(m, Mask::POSITION_TARGET_TYPEMASK_AZ_IGNORE, d.afz),
    ];
    let yaw = used(m, Mask::POSITION_TARGET_TYPEMASK_YAW_IGNORE, d.yaw);
    let yaw_rate = used(
        m,
        Mask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
        d.yaw_rate,
    );
    // BODY_NED is superseded in MAVLink, but it is the body frame PX4 takes.
    #[allow(deprecated)]
    let mut sp = match d.coordinate_frame {
        MavFrame::MAV_FRAME_LOCAL_NED => TrajectorySetpoint {
            position_ned_m: pos,
            velocity_ned_mps: vel,
            acceleration_ned_mps2: acc,
            yaw_rad: yaw,
            yaw_rate_radps: yaw_rate,
        },
        MavFrame::MAV_FRAME_BODY_NED => TrajectorySetpoint {
            position_ned_m: [None; 3],
            velocity_ned_mps: body_to_local(vel, heading_ned_rad),
            acceleration_ned_mps2: body_to_local(acc, heading_ned_rad),
            yaw_rad: yaw,
            yaw_rate_radps: yaw_rate,
        },
        other => return Err(SetpointRejection::UnsupportedFrame(other)),
    };
    let finite = |v: &[Option<f64>]| v.iter().flatten().all(|x| x.is_finite());
    if !(finite(&sp.position_ned_m)
        && finite(&sp.velocity_ned_mps)
        && finite(&sp.acceleration_ned_mps2)
        && finite(&[sp.yaw_rad, sp.yaw_rate_radps]))
    {
        return Err(SetpointRejection::NotFinite);
    }
    if sp.has_acceleration() && m.contains(Mask::POSITION_TARGET_TYPEMASK_FORCE_SET) {
        return Err(SetpointRejection::Force);
    }
    if !(sp.has_position() || sp.has_velocity() || sp.has_acceleration()) {
        return Err(SetpointRejection::Empty);
    }
    if let Some(y) = sp.yaw_rad.as_mut() {
        *y = uam_kinematics::frames::wrap_angle(*y);
    }
    Ok(sp)
}

/// A body-frame (forward, right, down) vector in the local NED frame, rotated
/// by the heading; as PX4, an ignored component counts as zero when at least
/// one is used, and the result is then used on all three axes.
fn body_to_local(v: [Option<f64>; 3], heading: f64) -> [Option<f64>; 3] {
    if v.iter().all(Option::is_none) {
        return [None; 3];
    }
    let [f, r, d] = v.map(|x| x.unwrap_or(0.0));
    let (s, c) = heading.sin_cos();
    [Some(c * f - s * r), Some(s * f + c * r), Some(d)]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(frame: MavFrame, mask: u16) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
        SET_POSITION_TARGET_LOCAL_NED_DATA {
            x: 1.0,
            y: 2.0,
            z: -3.0,
            vx: 0.5,
            vy: 0.0,
            vz: -0.25,
            afx: 0.1,
            afy: 0.2,
            afz: 0.3,
            yaw: 0.7,
            yaw_rate: 0.1,
            type_mask: Mask::from_bits_retain(mask),
            coordinate_frame: frame,
            ..SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
        }
    }

    #[test]
    #[allow(deprecated)] // MAV_FRAME_BODY_NED, which PX4 takes
    fn masks_select_fields_and_body_velocity_turns_with_the_heading() {
        // Position + yaw (MAVSDK's set_position_ned): 0x09F8 ignores v, a, yaw rate.
        let sp = parse_position_target(&msg(MavFrame::MAV_FRAME_LOCAL_NED, 0x09F8), 0.0).unwrap();
        assert_eq!(sp.position_ned_m, [Some(1.0), Some(2.0), Some(-3.0)]);
        assert!(!sp.has_velocity() && !sp.has_acceleration());
        assert!((sp.yaw_rad.unwrap() - 0.7).abs() < 1e-6);
        assert_eq!(sp.yaw_rate_radps, None);
        // Velocity in the body frame facing east: forward is east.
        let sp = parse_position_target(
            &msg(MavFrame::MAV_FRAME_BODY_NED, 0x05C7),
            std::f64::consts::FRAC_PI_2,
        )
        .unwrap();
        assert_eq!(sp.position_ned_m, [None; 3]);
        let v = sp.velocity_ned_mps.map(Option::unwrap);
        assert!(v[0].abs() < 1e-9 && (v[1] - 0.5).abs() < 1e-9 && (v[2] + 0.25).abs() < 1e-9);
        // Body frame with only a position: nothing is left.
        assert_eq!(
            parse_position_target(&msg(MavFrame::MAV_FRAME_BODY_NED, 0x09F8), 0.0),
            Err(SetpointRejection::Empty)
        );
    }

    #[test]
    #[allow(deprecated)] // the offset frames
    fn offset_frames_force_and_empty_masks_are_refused() {
        for f in [
            MavFrame::MAV_FRAME_LOCAL_OFFSET_NED,
            MavFrame::MAV_FRAME_BODY_OFFSET_NED,
            MavFrame::MAV_FRAME_GLOBAL,
        ] {
            assert_eq!(
                parse_position_target(&msg(f, 0x05C7), 0.0),
                Err(SetpointRejection::UnsupportedFrame(f))
            );
        }
        assert_eq!(
            parse_position_target(&msg(MavFrame::MAV_FRAME_LOCAL_NED, 0x023F), 0.0),
            Err(SetpointRejection::Force)
        );
        assert_eq!(
            parse_position_target(&msg(MavFrame::MAV_FRAME_LOCAL_NED, 0x01FF), 0.0),
            Err(SetpointRejection::Empty)
        );
        let mut nan = msg(MavFrame::MAV_FRAME_LOCAL_NED, 0x05C7);
        nan.vy = f32::NAN;
        assert_eq!(
            parse_position_target(&nan, 0.0),
            Err(SetpointRejection::NotFinite)
        );
        // A NaN in an ignored field does not matter.
        nan.vy = 0.0;
        nan.x = f32::NAN;
        assert!(parse_position_target(&nan, 0.0).is_ok());
    }
}
