//! Parsing of the autopilot's telemetry into plain structs in ENU/FLU.

use mavlink::dialects::common::{
    ATTITUDE_DATA, ATTITUDE_QUATERNION_DATA, COMMAND_ACK_DATA, HEARTBEAT_DATA,
    LOCAL_POSITION_NED_DATA, MavAutopilot, MavCmd, MavFrame, MavLandedState, MavMessage,
    MavModeFlag, MavResult, MavState, MavType, ODOMETRY_DATA,
};
use nalgebra::Vector3;
use uam_kinematics::frames::{
    frd_to_flu, ned_to_enu, quat_ned_frd_to_enu_flu, quat_to_matrix, quat_to_rpy,
    rpy_ned_frd_to_enu_flu, rpy_to_quat,
};

use crate::px4::Px4Mode;

/// A HEARTBEAT, decoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heartbeat {
    /// Vehicle or component type.
    pub mav_type: MavType,
    /// Autopilot family (`MAV_AUTOPILOT_INVALID` for a component that is not an autopilot).
    pub autopilot: MavAutopilot,
    /// `MAV_MODE_FLAG_SAFETY_ARMED` is set.
    pub armed: bool,
    /// `MAV_MODE_FLAG_CUSTOM_MODE_ENABLED` is set, so `mode` is meaningful.
    pub custom_mode_enabled: bool,
    /// PX4 mode decoded from `custom_mode`.
    pub mode: Px4Mode,
    /// The raw `custom_mode` word.
    pub custom_mode: u32,
    /// System status.
    pub system_status: MavState,
}

impl Heartbeat {
    /// Whether the sender is a flight controller (not a GCS, camera or companion).
    pub fn is_autopilot(&self) -> bool {
        self.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
            && !matches!(
                self.mav_type,
                MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER
            )
    }
}

/// LOCAL_POSITION_NED in ENU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPosition {
    /// Autopilot boot time, ms.
    pub time_boot_ms: u32,
    /// Position in the local world frame, ENU, m.
    pub position_enu_m: [f64; 3],
    /// Velocity in the local world frame, ENU, m/s.
    pub velocity_enu_mps: [f64; 3],
}

/// ATTITUDE or ATTITUDE_QUATERNION as the attitude of FLU in ENU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// Autopilot boot time, ms.
    pub time_boot_ms: u32,
    /// ZYX roll, pitch, yaw of the body (FLU) in the world (ENU), rad.
    pub rpy_rad: [f64; 3],
    /// The same attitude as a quaternion `[w, x, y, z]` (FLU → ENU).
    pub quat_wxyz: [f64; 4],
    /// Body angular rates about FLU axes, rad/s.
    pub body_rates_flu_radps: [f64; 3],
}

/// ODOMETRY in ENU/FLU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odometry {
    /// Timestamp of the autopilot, µs.
    pub time_usec: u64,
    /// Position, ENU, m.
    pub position_enu_m: [f64; 3],
    /// Attitude quaternion `[w, x, y, z]` (FLU → ENU).
    pub quat_wxyz: [f64; 4],
    /// Velocity in the world, ENU, m/s (rotated out of the body frame when sent in FRD).
    pub velocity_enu_mps: [f64; 3],
    /// Body angular rates about FLU axes, rad/s.
    pub body_rates_flu_radps: [f64; 3],
}

/// A COMMAND_ACK.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandAck {
    /// The command acknowledged.
    pub command: MavCmd,
    /// Its result.
    pub result: MavResult,
    /// The system the ACK is addressed to: the sender of the command (PX4
    /// fills it from the command's source system; 0 from senders that do not).
    pub target_system: u8,
    /// The component the ACK is addressed to (the command's source component).
    pub target_component: u8,
}

impl CommandAck {
    /// True when the ACK is addressed to `system`/`component` exactly.
    pub fn is_for(&self, system: u8, component: u8) -> bool {
        self.target_system == system && self.target_component == component
    }
}

/// One piece of autopilot telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Telemetry {
    /// HEARTBEAT.
    Heartbeat(Heartbeat),
    /// LOCAL_POSITION_NED.
    LocalPosition(LocalPosition),
    /// ATTITUDE or ATTITUDE_QUATERNION.
    Attitude(Attitude),
    /// ODOMETRY (only `MAV_FRAME_LOCAL_NED` poses are accepted).
    Odometry(Odometry),
    /// COMMAND_ACK.
    CommandAck(CommandAck),
    /// CURRENT_MODE.
    CurrentMode(CurrentMode),
    /// EXTENDED_SYS_STATE's `landed_state`: PX4's land detector (on the
    /// ground whenever disarmed), and in the air taking off or landing in
    /// the AUTO modes (PX4's `streams/EXTENDED_SYS_STATE.hpp`).
    LandedState(MavLandedState),
}

/// A CURRENT_MODE, decoded: the flight mode, sent by PX4 on every change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CurrentMode {
    /// PX4 mode decoded from `custom_mode`.
    pub mode: Px4Mode,
    /// The raw `custom_mode` word.
    pub custom_mode: u32,
}

fn f3(a: f32, b: f32, c: f32) -> [f64; 3] {
    [f64::from(a), f64::from(b), f64::from(c)]
}

fn finite<const N: usize>(v: &[f64; N]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Decodes a HEARTBEAT.
pub fn parse_heartbeat(d: &HEARTBEAT_DATA) -> Heartbeat {
    Heartbeat {
        mav_type: d.mavtype,
        autopilot: d.autopilot,
        armed: d
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
        custom_mode_enabled: d
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
        mode: Px4Mode::from_custom_mode(d.custom_mode),
        custom_mode: d.custom_mode,
        system_status: d.system_status,
    }
}

/// LOCAL_POSITION_NED to ENU; `None` if a value is not finite.
pub fn parse_local_position(d: &LOCAL_POSITION_NED_DATA) -> Option<LocalPosition> {
    let out = LocalPosition {
        time_boot_ms: d.time_boot_ms,
        position_enu_m: ned_to_enu(f3(d.x, d.y, d.z)),
        velocity_enu_mps: ned_to_enu(f3(d.vx, d.vy, d.vz)),
    };
    (finite(&out.position_enu_m) && finite(&out.velocity_enu_mps)).then_some(out)
}

/// ATTITUDE (FRD in NED) to FLU in ENU; `None` if a value is not finite.
pub fn parse_attitude(d: &ATTITUDE_DATA) -> Option<Attitude> {
    let rpy_ned = f3(d.roll, d.pitch, d.yaw);
    let rates = f3(d.rollspeed, d.pitchspeed, d.yawspeed);
    if !finite(&rpy_ned) || !finite(&rates) {
        return None;
    }
    let rpy = rpy_ned_frd_to_enu_flu(rpy_ned);
    Some(Attitude {
        time_boot_ms: d.time_boot_ms,
        rpy_rad: rpy,
        quat_wxyz: rpy_to_quat(rpy),
        body_rates_flu_radps: frd_to_flu(rates),
    })
}

fn unit_quat(q: [f64; 4]) -> Option<[f64; 4]> {
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    (n.is_finite() && n > 1e-6).then(|| q.map(|x| x / n))
}

/// ATTITUDE_QUATERNION (FRD → NED) to FLU → ENU; `None` if it is not finite or zero.
pub fn parse_attitude_quaternion(d: &ATTITUDE_QUATERNION_DATA) -> Option<Attitude> {
    let q_ned = unit_quat([
        f64::from(d.q1),
        f64::from(d.q2),
        f64::from(d.q3),
        f64::from(d.q4),
    ])?;
    let rates = f3(d.rollspeed, d.pitchspeed, d.yawspeed);
    if !finite(&rates) {
        return None;
    }
    let q = quat_ned_frd_to_enu_flu(q_ned);
    Some(Attitude {
        time_boot_ms: d.time_boot_ms,
        rpy_rad: quat_to_rpy(q),
        quat_wxyz: q,
        body_rates_flu_radps: frd_to_flu(rates),
    })
}

/// ODOMETRY to ENU/FLU. Accepts a pose in `MAV_FRAME_LOCAL_NED` and a velocity
/// in `MAV_FRAME_LOCAL_NED` or `MAV_FRAME_BODY_FRD` (PX4 sends the latter);
/// anything else, or a non-finite value, gives `None`.
pub fn parse_odometry(d: &ODOMETRY_DATA) -> Option<Odometry> {
    if d.frame_id != MavFrame::MAV_FRAME_LOCAL_NED {
        return None;
    }
    let q_ned = unit_quat(d.q.map(f64::from))?;
    let q = quat_ned_frd_to_enu_flu(q_ned);
    let v = f3(d.vx, d.vy, d.vz);
    let velocity_enu_mps = match d.child_frame_id {
        MavFrame::MAV_FRAME_LOCAL_NED => ned_to_enu(v),
        MavFrame::MAV_FRAME_BODY_FRD => {
            let v_flu = frd_to_flu(v);
            let w = quat_to_matrix(q) * Vector3::new(v_flu[0], v_flu[1], v_flu[2]);
            [w.x, w.y, w.z]
        }
        _ => return None,
    };
    let out = Odometry {
        time_usec: d.time_usec,
        position_enu_m: ned_to_enu(f3(d.x, d.y, d.z)),
        quat_wxyz: q,
        velocity_enu_mps,
        body_rates_flu_radps: frd_to_flu(f3(d.rollspeed, d.pitchspeed, d.yawspeed)),
    };
    (finite(&out.position_enu_m)
        && finite(&out.velocity_enu_mps)
        && finite(&out.body_rates_flu_radps))
    .then_some(out)
}

/// Decodes COMMAND_ACK.
pub fn parse_command_ack(d: &COMMAND_ACK_DATA) -> CommandAck {
    CommandAck {
        command: d.command,
        result: d.result,
        target_system: d.target_system,
        target_component: d.target_component,
    }
}

/// The telemetry a message carries, if it is one of the kinds the stack uses
/// and its values are usable.
pub fn parse_telemetry(msg: &MavMessage) -> Option<Telemetry> {
    match msg {
        MavMessage::HEARTBEAT(d) => Some(Telemetry::Heartbeat(parse_heartbeat(d))),
        MavMessage::LOCAL_POSITION_NED(d) => parse_local_position(d).map(Telemetry::LocalPosition),
        MavMessage::ATTITUDE(d) => parse_attitude(d).map(Telemetry::Attitude),
        MavMessage::ATTITUDE_QUATERNION(d) => parse_attitude_quaternion(d).map(Telemetry::Attitude),
        MavMessage::ODOMETRY(d) => parse_odometry(d).map(Telemetry::Odometry),
        MavMessage::COMMAND_ACK(d) => Some(Telemetry::CommandAck(parse_command_ack(d))),
        MavMessage::CURRENT_MODE(d) => Some(Telemetry::CurrentMode(CurrentMode {
            mode: Px4Mode::from_custom_mode(d.custom_mode),
            custom_mode: d.custom_mode,
        })),
        MavMessage::EXTENDED_SYS_STATE(d) => Some(Telemetry::LandedState(d.landed_state)),
        _ => None,
    }
}
