//! Builders of the messages the bridge and the emulated autopilot send.
//!
//! Inputs are in the stack's frames (world ENU, body FLU); the conversion to
//! MAVLink's NED/FRD is done here through [`uam_kinematics::frames`].

use mavlink::dialects::common::{
    COMMAND_ACK_DATA, COMMAND_LONG_DATA, CURRENT_MODE_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd,
    MavFrame, MavMessage, MavModeFlag, MavResult, MavSeverity, MavStandardMode, MavState, MavType,
    PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA, STATUSTEXT_DATA,
};
use uam_kinematics::frames::{enu_to_ned, ned_to_enu};

use crate::px4::Px4Mode;

/// Component id of an onboard (companion) computer, `MAV_COMP_ID_ONBOARD_COMPUTER`.
pub const COMPONENT_ONBOARD_COMPUTER: u8 = 191;
/// Component id of the autopilot, `MAV_COMP_ID_AUTOPILOT1`.
pub const COMPONENT_AUTOPILOT: u8 = 1;
/// `type_mask` of a velocity + yaw-rate setpoint: position, acceleration and
/// yaw ignored (bits 0–2, 6–8, 10), velocity and yaw rate used.
pub const VELOCITY_YAW_RATE_TYPE_MASK: u16 = 0x05C7;
/// `param2` of `MAV_CMD_COMPONENT_ARM_DISARM` that forces arming or disarming.
pub const ARM_FORCE_MAGIC: f32 = 21196.0;

/// MAVLink message ids used by the stack (common dialect).
pub mod message_id {
    /// HEARTBEAT.
    pub const HEARTBEAT: u32 = 0;
    /// ATTITUDE (Euler angles, NED/FRD).
    pub const ATTITUDE: u32 = 30;
    /// ATTITUDE_QUATERNION (FRD→NED).
    pub const ATTITUDE_QUATERNION: u32 = 31;
    /// LOCAL_POSITION_NED.
    pub const LOCAL_POSITION_NED: u32 = 32;
    /// SET_POSITION_TARGET_LOCAL_NED.
    pub const SET_POSITION_TARGET_LOCAL_NED: u32 = 84;
    /// ODOMETRY.
    pub const ODOMETRY: u32 = 331;
    /// CURRENT_MODE: the flight mode, sent on every mode change (PX4 streams
    /// it at 0.5 Hz by default and at a requested rate on change).
    pub const CURRENT_MODE: u32 = 436;
    /// EXTENDED_SYS_STATE: the landed state (PX4 streams it at 5 Hz on its
    /// onboard link, 1 Hz on others).
    pub const EXTENDED_SYS_STATE: u32 = 245;
}

/// Address of the receiver of a command or a setpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target {
    /// Target system id (the vehicle).
    pub system: u8,
    /// Target component id (1 for the autopilot).
    pub component: u8,
}

impl Default for Target {
    fn default() -> Self {
        Self {
            system: 1,
            component: COMPONENT_AUTOPILOT,
        }
    }
}

/// A velocity and yaw-rate setpoint in the stack's world frame (ENU).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VelocitySetpoint {
    /// Velocity of the body in the world, ENU, m/s.
    pub velocity_enu_mps: [f64; 3],
    /// Yaw rate about the world's up axis (counter-clockwise seen from above positive), rad/s.
    pub yaw_rate_radps: f64,
}

impl VelocitySetpoint {
    /// The zero setpoint: hover in place.
    pub const ZERO: Self = Self {
        velocity_enu_mps: [0.0; 3],
        yaw_rate_radps: 0.0,
    };

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.velocity_enu_mps.iter().all(|v| v.is_finite()) && self.yaw_rate_radps.is_finite()
    }
}

/// SET_POSITION_TARGET_LOCAL_NED with velocity and yaw rate only
/// (`type_mask` [`VELOCITY_YAW_RATE_TYPE_MASK`], `MAV_FRAME_LOCAL_NED`).
///
/// The ENU velocity becomes NED and the yaw rate about up becomes the yaw rate
/// about down (its sign flips).
pub fn velocity_setpoint(
    time_boot_ms: u32,
    target: Target,
    setpoint: &VelocitySetpoint,
) -> MavMessage {
    let v = enu_to_ned(setpoint.velocity_enu_mps);
    let yaw_rate_ned = enu_to_ned([0.0, 0.0, setpoint.yaw_rate_radps])[2];
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        x: 0.0,
        y: 0.0,
        z: 0.0,
        vx: v[0] as f32,
        vy: v[1] as f32,
        vz: v[2] as f32,
        afx: 0.0,
        afy: 0.0,
        afz: 0.0,
        yaw: 0.0,
        yaw_rate: yaw_rate_ned as f32,
        type_mask: PositionTargetTypemask::from_bits_retain(VELOCITY_YAW_RATE_TYPE_MASK),
        target_system: target.system,
        target_component: target.component,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    })
}

/// The ENU velocity setpoint carried by a SET_POSITION_TARGET_LOCAL_NED, if it
/// is a velocity + yaw-rate setpoint in `MAV_FRAME_LOCAL_NED` with finite values.
pub fn parse_velocity_setpoint(
    data: &SET_POSITION_TARGET_LOCAL_NED_DATA,
) -> Option<VelocitySetpoint> {
    if data.type_mask.bits() != VELOCITY_YAW_RATE_TYPE_MASK
        || data.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED
    {
        return None;
    }
    let sp = VelocitySetpoint {
        velocity_enu_mps: ned_to_enu([f64::from(data.vx), f64::from(data.vy), f64::from(data.vz)]),
        yaw_rate_radps: ned_to_enu([0.0, 0.0, f64::from(data.yaw_rate)])[2],
    };
    sp.is_finite().then_some(sp)
}

/// HEARTBEAT of an onboard controller (`MAV_TYPE_ONBOARD_CONTROLLER`, no
/// autopilot), `MAV_STATE_ACTIVE`. Send it with component id
/// [`COMPONENT_ONBOARD_COMPUTER`].
pub fn onboard_heartbeat() -> MavMessage {
    onboard_heartbeat_with(MavState::MAV_STATE_ACTIVE)
}

/// HEARTBEAT of an onboard controller reporting `system_status`
/// (`MAV_STATE_CRITICAL` when part of the companion's stack is down).
pub fn onboard_heartbeat_with(system_status: MavState) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status,
        mavlink_version: mavlink::dialects::common::MINOR_MAVLINK_VERSION,
    })
}

/// STATUSTEXT with `severity`; `text` is cut to the 50 bytes of one chunk
/// (at a character boundary).
pub fn statustext(severity: MavSeverity, text: &str) -> MavMessage {
    let mut end = text.len().min(50);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: text[..end].into(),
        ..STATUSTEXT_DATA::DEFAULT
    })
}

/// HEARTBEAT of a PX4 quadrotor autopilot in `mode`, armed or not.
pub fn px4_heartbeat(mode: Px4Mode, armed: bool) -> MavMessage {
    let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
    if matches!(mode, Px4Mode::Offboard | Px4Mode::Position)
        || mode.main_sub().0 == crate::px4::main_mode::AUTO
    {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
    }
    if armed {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: mode.to_custom_mode(),
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode,
        system_status: if armed {
            MavState::MAV_STATE_ACTIVE
        } else {
            MavState::MAV_STATE_STANDBY
        },
        mavlink_version: mavlink::dialects::common::MINOR_MAVLINK_VERSION,
    })
}

/// CURRENT_MODE as PX4 sends it: its `custom_mode` word, the same as the
/// intended one (the mode the vehicle is in is the one last selected, as far
/// as the stack can tell), and the standard mode where one matches.
pub fn px4_current_mode(mode: Px4Mode) -> MavMessage {
    let standard_mode = match mode {
        Px4Mode::Position => MavStandardMode::MAV_STANDARD_MODE_POSITION_HOLD,
        Px4Mode::Altitude => MavStandardMode::MAV_STANDARD_MODE_ALTITUDE_HOLD,
        Px4Mode::AutoLand => MavStandardMode::MAV_STANDARD_MODE_LAND,
        Px4Mode::AutoTakeoff => MavStandardMode::MAV_STANDARD_MODE_TAKEOFF,
        _ => MavStandardMode::MAV_STANDARD_MODE_NON_STANDARD,
    };
    MavMessage::CURRENT_MODE(CURRENT_MODE_DATA {
        custom_mode: mode.to_custom_mode(),
        intended_custom_mode: mode.to_custom_mode(),
        standard_mode,
    })
}

/// COMMAND_LONG with `command` and its seven parameters (confirmation 0).
pub fn command_long(target: Target, command: MavCmd, params: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: params[0],
        param2: params[1],
        param3: params[2],
        param4: params[3],
        param5: params[4],
        param6: params[5],
        param7: params[6],
        command,
        target_system: target.system,
        target_component: target.component,
        confirmation: 0,
    })
}

/// `MAV_CMD_DO_SET_MODE` to a PX4 mode: param1 = 1 (custom mode enabled),
/// param2 = main mode, param3 = sub mode. OFFBOARD is param2 = 6.
pub fn set_mode(target: Target, mode: Px4Mode) -> MavMessage {
    let (main, sub) = mode.main_sub();
    command_long(
        target,
        MavCmd::MAV_CMD_DO_SET_MODE,
        [
            f32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits()),
            f32::from(main),
            f32::from(sub),
            0.0,
            0.0,
            0.0,
            0.0,
        ],
    )
}

/// `MAV_CMD_COMPONENT_ARM_DISARM`: param1 = 1 arms, 0 disarms (not forced).
pub fn arm_disarm(target: Target, arm: bool) -> MavMessage {
    command_long(
        target,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [if arm { 1.0 } else { 0.0 }, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// `MAV_CMD_SET_MESSAGE_INTERVAL`: param1 = message id, param2 = interval in µs
/// (−1 stops the stream, 0 asks for the default rate).
pub fn set_message_interval(target: Target, message_id: u32, interval_us: i64) -> MavMessage {
    command_long(
        target,
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [
            message_id as f32,
            interval_us as f32,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
    )
}

/// Interval in µs of a stream at `rate_hz` (−1, "stop", for a zero, negative or non-finite rate).
pub fn interval_us_of_rate(rate_hz: f64) -> i64 {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        (1e6 / rate_hz).round().max(1.0) as i64
    } else {
        -1
    }
}

/// COMMAND_ACK of `command` with `result`, addressed to `to` (the sender
/// of the command, as PX4 does).
pub fn command_ack(command: MavCmd, result: MavResult, to: Target) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        target_system: to.system,
        target_component: to.component,
        ..COMMAND_ACK_DATA::DEFAULT
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::MessageData;
    use mavlink::dialects::common::{
        ATTITUDE_DATA, ATTITUDE_QUATERNION_DATA, LOCAL_POSITION_NED_DATA, ODOMETRY_DATA,
    };

    fn sp_data(msg: &MavMessage) -> &SET_POSITION_TARGET_LOCAL_NED_DATA {
        match msg {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) => d,
            other => panic!("not a setpoint: {other:?}"),
        }
    }

    #[test]
    fn type_mask_is_velocity_and_yaw_rate() {
        use PositionTargetTypemask as M;
        let mask = M::POSITION_TARGET_TYPEMASK_X_IGNORE
            | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
            | M::POSITION_TARGET_TYPEMASK_Z_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
            | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE;
        assert_eq!(mask.bits(), VELOCITY_YAW_RATE_TYPE_MASK);
        let msg = velocity_setpoint(7, Target::default(), &VelocitySetpoint::ZERO);
        let d = sp_data(&msg);
        assert_eq!(d.type_mask.bits(), 0x05C7);
        assert!(!d.type_mask.contains(M::POSITION_TARGET_TYPEMASK_VX_IGNORE));
        assert!(
            !d.type_mask
                .contains(M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
        );
        assert_eq!(d.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
        assert_eq!(d.time_boot_ms, 7);
        assert_eq!((d.target_system, d.target_component), (1, 1));
    }

    #[test]
    fn setpoint_signs_on_every_axis_and_yaw() {
        let t = Target::default();
        // East → NED y (east) positive.
        let d = velocity_setpoint(
            0,
            t,
            &VelocitySetpoint {
                velocity_enu_mps: [1.0, 0.0, 0.0],
                yaw_rate_radps: 0.0,
            },
        );
        let d = sp_data(&d);
        assert_eq!((d.vx, d.vy, d.vz), (0.0, 1.0, 0.0));
        // North → NED x positive.
        let d = velocity_setpoint(
            0,
            t,
            &VelocitySetpoint {
                velocity_enu_mps: [0.0, 2.0, 0.0],
                yaw_rate_radps: 0.0,
            },
        );
        let d = sp_data(&d);
        assert_eq!((d.vx, d.vy, d.vz), (2.0, 0.0, 0.0));
        // Up → NED z negative.
        let d = velocity_setpoint(
            0,
            t,
            &VelocitySetpoint {
                velocity_enu_mps: [0.0, 0.0, 0.5],
                yaw_rate_radps: 0.0,
            },
        );
        let d = sp_data(&d);
        assert_eq!((d.vx, d.vy, d.vz), (0.0, 0.0, -0.5));
        // Counter-clockwise (ENU +) yaw rate → clockwise-positive NED yaw rate negative.
        let d = velocity_setpoint(
            0,
            t,
            &VelocitySetpoint {
                velocity_enu_mps: [0.0; 3],
                yaw_rate_radps: 0.3,
            },
        );
        let d = sp_data(&d);
        assert_eq!(d.yaw_rate, -0.3);
        assert_eq!((d.yaw, d.x, d.afx), (0.0, 0.0, 0.0));
    }

    #[test]
    fn setpoint_round_trip_and_rejections() {
        let sp = VelocitySetpoint {
            velocity_enu_mps: [0.25, -1.5, 0.75],
            yaw_rate_radps: -0.125,
        };
        let msg = velocity_setpoint(0, Target::default(), &sp);
        let mut d = sp_data(&msg).clone();
        assert_eq!(parse_velocity_setpoint(&d), Some(sp));
        d.vz = f32::NAN;
        assert_eq!(parse_velocity_setpoint(&d), None);
        let mut d = sp_data(&msg).clone();
        d.coordinate_frame = MavFrame::MAV_FRAME_BODY_FRD;
        assert_eq!(parse_velocity_setpoint(&d), None);
        let mut d = sp_data(&msg).clone();
        d.type_mask = PositionTargetTypemask::empty();
        assert_eq!(parse_velocity_setpoint(&d), None);
    }

    #[test]
    fn heartbeats_and_commands() {
        let MavMessage::HEARTBEAT(hb) = onboard_heartbeat() else {
            panic!()
        };
        assert_eq!(hb.mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
        assert_eq!(hb.mavlink_version, 3);
        let MavMessage::HEARTBEAT(hb) = px4_heartbeat(Px4Mode::Offboard, true) else {
            panic!()
        };
        assert_eq!(hb.custom_mode, 6 << 16);
        assert!(
            hb.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        );
        assert!(
            hb.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        );
        let MavMessage::HEARTBEAT(hb) = px4_heartbeat(Px4Mode::AutoLoiter, false) else {
            panic!()
        };
        assert!(
            !hb.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        );
        assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);

        let t = Target {
            system: 3,
            component: 1,
        };
        let MavMessage::COMMAND_LONG(c) = set_mode(t, Px4Mode::Offboard) else {
            panic!()
        };
        assert_eq!(c.command, MavCmd::MAV_CMD_DO_SET_MODE);
        assert_eq!((c.param1, c.param2, c.param3), (1.0, 6.0, 0.0));
        assert_eq!(c.target_system, 3);
        let MavMessage::COMMAND_LONG(c) = set_mode(t, Px4Mode::AutoLoiter) else {
            panic!()
        };
        assert_eq!((c.param1, c.param2, c.param3), (1.0, 4.0, 3.0));
        let MavMessage::COMMAND_LONG(c) = arm_disarm(t, true) else {
            panic!()
        };
        assert_eq!(
            (c.command, c.param1),
            (MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        );
        let MavMessage::COMMAND_LONG(c) = arm_disarm(t, false) else {
            panic!()
        };
        assert_eq!(c.param1, 0.0);
        let MavMessage::COMMAND_LONG(c) =
            set_message_interval(t, message_id::ATTITUDE, interval_us_of_rate(50.0))
        else {
            panic!()
        };
        assert_eq!(c.command, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL);
        assert_eq!((c.param1, c.param2), (30.0, 20_000.0));
        assert_eq!(interval_us_of_rate(0.0), -1);
        assert_eq!(interval_us_of_rate(f64::NAN), -1);
    }

    #[test]
    fn statustext_and_heartbeat_status() {
        let MavMessage::STATUSTEXT(t) =
            statustext(MavSeverity::MAV_SEVERITY_CRITICAL, "stack: planner down")
        else {
            panic!()
        };
        assert_eq!(t.severity, MavSeverity::MAV_SEVERITY_CRITICAL);
        assert_eq!(
            t.text.to_str().unwrap().trim_end_matches('\0'),
            "stack: planner down"
        );
        // Cut to one 50-byte chunk, never inside a character.
        let long = "é".repeat(40);
        let MavMessage::STATUSTEXT(t) = statustext(MavSeverity::MAV_SEVERITY_INFO, &long) else {
            panic!()
        };
        assert_eq!(
            t.text.to_str().unwrap().trim_end_matches('\0'),
            "é".repeat(25)
        );
        let MavMessage::HEARTBEAT(h) = onboard_heartbeat_with(MavState::MAV_STATE_CRITICAL) else {
            panic!()
        };
        assert_eq!(h.system_status, MavState::MAV_STATE_CRITICAL);
        let to = Target {
            system: 1,
            component: 191,
        };
        let MavMessage::COMMAND_ACK(a) = command_ack(
            MavCmd::MAV_CMD_DO_SET_MODE,
            MavResult::MAV_RESULT_ACCEPTED,
            to,
        ) else {
            panic!()
        };
        assert_eq!((a.target_system, a.target_component), (1, 191));
    }

    #[test]
    fn message_ids_match_the_dialect() {
        assert_eq!(message_id::HEARTBEAT, HEARTBEAT_DATA::ID);
        assert_eq!(message_id::ATTITUDE, ATTITUDE_DATA::ID);
        assert_eq!(
            message_id::ATTITUDE_QUATERNION,
            ATTITUDE_QUATERNION_DATA::ID
        );
        assert_eq!(message_id::LOCAL_POSITION_NED, LOCAL_POSITION_NED_DATA::ID);
        assert_eq!(
            message_id::SET_POSITION_TARGET_LOCAL_NED,
            SET_POSITION_TARGET_LOCAL_NED_DATA::ID
        );
        assert_eq!(message_id::ODOMETRY, ODOMETRY_DATA::ID);
    }
}
