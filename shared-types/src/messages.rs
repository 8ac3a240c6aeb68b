//! The messages of the topic table (DESIGN.md §2).

use crate::{Header, MAX_JOINTS, MAX_LEVELS, Message, Text};
use iceoryx2::prelude::ZeroCopySend;

macro_rules! message {
    ($t:ident, $name:literal, $size:literal) => {
        impl Message for $t {
            const TYPE_NAME: &'static str = $name;
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        }
        const _: () = assert!(core::mem::size_of::<$t>() == $size);
    };
}

/// A pose from motion capture (or the simulator's emulated mocap).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::MocapPose")]
pub struct MocapPose {
    /// Header; `stamp_ns` is the capture time.
    pub header: Header,
    /// Position in the world (ENU), m.
    pub position_w_m: [f64; 3],
    /// Orientation as ZYX Euler angles (roll, pitch, yaw), rad.
    pub rpy_rad: [f64; 3],
    /// 1 when the tracker saw the rigid body in this frame, 0 otherwise.
    pub tracked: u64,
}
message!(MocapPose, "uam::MocapPose", 288);

/// Measured joint state of the arm, each bus cycle.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::JointState")]
pub struct JointState {
    /// Header; `stamp_ns` is the time of the bus read.
    pub header: Header,
    /// Number of valid joints.
    pub count: u64,
    /// Measured joint positions, rad.
    pub q_rad: [f64; MAX_JOINTS],
    /// Measured joint velocities, rad/s.
    pub qdot_radps: [f64; MAX_JOINTS],
    /// Goal positions last written to the servos, rad.
    pub goal_rad: [f64; MAX_JOINTS],
    /// Bit i set when servo i answered in this cycle.
    pub servo_ok_mask: u64,
    /// 1 when the gripper is commanded closed.
    pub gripper_closed: u64,
}
message!(JointState, "uam::JointState", 448);

/// Flight mode of the autopilot, as the bridge decodes it.
#[repr(u64)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FlightMode {
    /// Not known (no heartbeat yet, or a mode this stack does not name).
    #[default]
    Unknown = 0,
    /// Manual or stabilised flight.
    Manual = 1,
    /// Position control by the pilot.
    Position = 2,
    /// Hold (PX4 AUTO.LOITER): the autopilot's own failsafe hover.
    Hold = 3,
    /// Offboard: the autopilot follows this stack's setpoints.
    Offboard = 4,
    /// Landing.
    Land = 5,
}

impl FlightMode {
    /// The mode of a raw value; unknown values read as `Unknown`.
    pub fn from_u64(v: u64) -> FlightMode {
        match v {
            1 => FlightMode::Manual,
            2 => FlightMode::Position,
            3 => FlightMode::Hold,
            4 => FlightMode::Offboard,
            5 => FlightMode::Land,
            _ => FlightMode::Unknown,
        }
    }
}

/// Autopilot telemetry, converted to ENU/FLU by the MAVLink bridge.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::AutopilotState")]
pub struct AutopilotState {
    /// Header; `stamp_ns` is the time the telemetry was received.
    pub header: Header,
    /// Local position (ENU), m.
    pub position_w_m: [f64; 3],
    /// Local velocity (ENU), m/s.
    pub velocity_w_mps: [f64; 3],
    /// Attitude as ZYX Euler angles of FLU in ENU, rad.
    pub rpy_rad: [f64; 3],
    /// Body angular velocity (FLU), rad/s.
    pub angular_velocity_b_radps: [f64; 3],
    /// 1 when armed.
    pub armed: u64,
    /// [`FlightMode`] as a number.
    pub mode: u64,
    /// The raw MAVLink `custom_mode` of the last heartbeat.
    pub custom_mode: u64,
    /// 1 while the autopilot's heartbeat is fresh.
    pub heartbeat_ok: u64,
    /// 1 once attitude telemetry has been received.
    pub attitude_valid: u64,
    /// 1 once position telemetry has been received.
    pub position_valid: u64,
}
message!(AutopilotState, "uam::AutopilotState", 376);

/// Reason bits of an invalid [`UamState`] (`invalid_reasons`).
pub mod invalid {
    /// No body mocap yet, or older than its timeout.
    pub const BODY_STALE: u64 = 1 << 0;
    /// No target mocap yet, or older than its timeout. Not fatal while the
    /// joint state reports the gripper closed: the object is in the gripper,
    /// its marker is often hidden, and the target pose follows the EE.
    pub const TARGET_STALE: u64 = 1 << 1;
    /// No joint state yet, or older than its timeout.
    pub const JOINTS_STALE: u64 = 1 << 2;
    /// No autopilot state, or older than its timeout (attitude from mocap).
    pub const AUTOPILOT_STALE: u64 = 1 << 3;
    /// An input held a non-finite number.
    pub const NON_FINITE: u64 = 1 << 4;
    /// The last body sample jumped beyond the gate and was rejected.
    pub const BODY_OUTLIER: u64 = 1 << 5;
    /// The last target sample jumped beyond the gate and was rejected.
    pub const TARGET_OUTLIER: u64 = 1 << 6;
    /// The joint state reports fewer joints than the airframe has.
    pub const JOINT_COUNT: u64 = 1 << 7;
    /// The last sample of an input was stamped more than
    /// [`crate::stamp::FUTURE_MARGIN_NS`] ahead of the estimator's clock and
    /// was dropped (not fatal by itself: the input goes stale if it goes on).
    pub const FUTURE_STAMP: u64 = 1 << 8;

    /// Bits that make a state unusable for planning. Autopilot staleness,
    /// a rejected outlier and a dropped future-stamped sample only degrade
    /// it (mocap attitude and filter prediction stand in); target staleness
    /// does not count while the gripper holds the target.
    pub const FATAL: u64 = BODY_STALE | TARGET_STALE | JOINTS_STALE | NON_FINITE | JOINT_COUNT;

    /// Names of the bits, lowest first.
    pub const NAMES: [&str; 9] = [
        "body_stale",
        "target_stale",
        "joints_stale",
        "autopilot_stale",
        "non_finite",
        "body_outlier",
        "target_outlier",
        "joint_count",
        "future_stamp",
    ];
}

/// The fused state of the UAM, published on each body mocap sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::UamState")]
pub struct UamState {
    /// Header; `stamp_ns` is the body mocap sample time.
    pub header: Header,
    /// 1 when the state can be planned on (no bit of [`invalid::FATAL`]).
    pub valid: u64,
    /// Bits of [`invalid`].
    pub invalid_reasons: u64,
    /// Body position (ENU), m.
    pub body_position_w_m: [f64; 3],
    /// Body velocity (ENU), m/s.
    pub body_velocity_w_mps: [f64; 3],
    /// Body attitude, ZYX Euler, rad.
    pub body_rpy_rad: [f64; 3],
    /// Body yaw rate, rad/s.
    pub body_yaw_rate_radps: f64,
    /// Number of valid joints.
    pub joint_count: u64,
    /// Joint positions, rad.
    pub q_rad: [f64; MAX_JOINTS],
    /// Joint velocities, rad/s.
    pub qdot_radps: [f64; MAX_JOINTS],
    /// End-effector position (ENU), m, by forward kinematics.
    pub ee_position_w_m: [f64; 3],
    /// End-effector attitude, ZYX Euler, rad.
    pub ee_rpy_rad: [f64; 3],
    /// Target position (ENU), m.
    pub target_position_w_m: [f64; 3],
    /// Target velocity (ENU), m/s: ẋ_t of the paper's Eq. 8.
    pub target_velocity_w_mps: [f64; 3],
    /// Target attitude, ZYX Euler, rad.
    pub target_rpy_rad: [f64; 3],
    /// Target yaw rate, rad/s.
    pub target_yaw_rate_radps: f64,
    /// Outliers rejected so far (body and target).
    pub outliers_rejected: u64,
    /// 1 when the gripper is commanded closed (from the joint state).
    pub gripper_closed: u64,
}
message!(UamState, "uam::UamState", 608);

/// Body-velocity reference of the planner, in the world frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::BodyVelocityRef")]
pub struct BodyVelocityRef {
    /// Header; `stamp_ns` is the stamp of the state it was computed from.
    pub header: Header,
    /// Velocity (ENU), m/s.
    pub velocity_w_mps: [f64; 3],
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
}
message!(BodyVelocityRef, "uam::BodyVelocityRef", 264);

/// Joint-rate reference of the planner.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::JointVelocityRef")]
pub struct JointVelocityRef {
    /// Header; `stamp_ns` is the stamp of the state it was computed from.
    pub header: Header,
    /// Number of valid joints.
    pub count: u64,
    /// Joint rates, rad/s.
    pub qdot_radps: [f64; MAX_JOINTS],
}
message!(JointVelocityRef, "uam::JointVelocityRef", 304);

/// Gripper command of the planner (on change and at 2 Hz).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::GripperCmd")]
pub struct GripperCmd {
    /// Header.
    pub header: Header,
    /// 1 to close, 0 to open.
    pub close: u64,
}
message!(GripperCmd, "uam::GripperCmd", 240);

/// Mission phase of the planner.
#[repr(u64)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Phase {
    /// Waiting for the first valid state.
    #[default]
    Init = 0,
    /// Hold the EE setpoint while minimising the CoG shift.
    Steady = 1,
    /// Track the moving target.
    Approach = 2,
    /// Close the gripper once the EE stayed within tolerance.
    Grasp = 3,
    /// Rise by the configured height.
    Disengage = 4,
    /// Hold the final pose.
    Hold = 5,
}

impl Phase {
    /// The phase of a raw value; unknown values read as `Init`.
    pub fn from_u64(v: u64) -> Phase {
        match v {
            1 => Phase::Steady,
            2 => Phase::Approach,
            3 => Phase::Grasp,
            4 => Phase::Disengage,
            5 => Phase::Hold,
            _ => Phase::Init,
        }
    }

    /// Lower-case name of the phase.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Init => "init",
            Phase::Steady => "steady",
            Phase::Approach => "approach",
            Phase::Grasp => "grasp",
            Phase::Disengage => "disengage",
            Phase::Hold => "hold",
        }
    }
}

/// Why the planner did not publish references (`PlannerStatus::skip_reason`).
pub mod skip {
    /// References were published.
    pub const NONE: u64 = 0;
    /// The state was flagged invalid by the estimator.
    pub const STATE_INVALID: u64 = 1;
    /// The state was older than the staleness timeout.
    pub const STATE_STALE: u64 = 2;
    /// The solver failed.
    pub const SOLVER_FAILED: u64 = 3;
    /// The solution was not finite or broke a bound beyond tolerance.
    pub const BAD_SOLUTION: u64 = 4;
    /// No state arrived for longer than the staleness timeout.
    pub const NO_STATE: u64 = 5;
    /// The state was stamped more than [`crate::stamp::FUTURE_MARGIN_NS`]
    /// ahead of the planner's clock.
    pub const STATE_FUTURE: u64 = 6;
}

/// Planner status: phase, per-level residuals, active bounds, solve time.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::PlannerStatus")]
pub struct PlannerStatus {
    /// Header; carries the trace of the state it answers.
    pub header: Header,
    /// [`Phase`] as a number.
    pub phase: u64,
    /// 1 when references were published for this state.
    pub published: u64,
    /// A value of [`skip`] when nothing was published.
    pub skip_reason: u64,
    /// Planner mode: 0 paper, 1 hard joint limits, 2 weighted QP, 3 NSB.
    pub mode: u64,
    /// Solver backend that produced the answer: 0 clarabel, 1 native, 2 weighted, 3 NSB.
    pub backend: u64,
    /// Cycles on which the native backend fell back to clarabel, so far.
    pub fallbacks: u64,
    /// Number of valid entries of `residual_norm`.
    pub level_count: u64,
    /// Residual norm per level, highest priority first.
    pub residual_norm: [f64; MAX_LEVELS],
    /// Bit i set when variable i of ξ_c sits on a bound.
    pub active_bounds_mask: u64,
    /// Solve time, µs.
    pub solve_time_us: f64,
    /// Solver iterations, summed over levels.
    pub iterations: u64,
    /// End-effector position error to its current target, m.
    pub ee_error_m: f64,
    /// Horizontal CoG shift of the arm, m.
    pub cog_shift_m: f64,
    /// Joint-limit task value σ_L.
    pub sigma_l: f64,
    /// CoG task value σ_G, m².
    pub sigma_g: f64,
    /// Bit 0: the EE Euler map is near singular (damped inverse used).
    pub flags: u64,
}
message!(PlannerStatus, "uam::PlannerStatus", 400);

/// Published by a sink (arm driver after the bus write, MAVLink bridge after
/// the UDP send): the final trace and the on-the-wire time.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::HopTrace")]
pub struct HopTrace {
    /// Header; its trace ends with the sink's hop (`send_ns` = wire time).
    pub header: Header,
    /// [`crate::NodeId`] of the sink, as a number.
    pub sink: u64,
    /// Monotonic time the bytes left on the wire, ns.
    pub wire_ns: u64,
    /// Sequence number of the reference that was written.
    pub ref_seq: u64,
}
message!(HopTrace, "uam::HopTrace", 256);

/// Life-cycle state of a service ([`Health::state`]).
#[repr(u64)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ServiceState {
    /// Starting up.
    #[default]
    Starting = 0,
    /// Running normally.
    Ok = 1,
    /// Running, but an input or a device is missing or faulty.
    Degraded = 2,
    /// Not able to do its job.
    Error = 3,
    /// Shutting down.
    Stopping = 4,
}

impl ServiceState {
    /// The state of a raw value; unknown values read as `Error`.
    pub fn from_u64(v: u64) -> ServiceState {
        match v {
            0 => ServiceState::Starting,
            1 => ServiceState::Ok,
            2 => ServiceState::Degraded,
            4 => ServiceState::Stopping,
            _ => ServiceState::Error,
        }
    }

    /// Lower-case name of the state.
    pub fn name(self) -> &'static str {
        match self {
            ServiceState::Starting => "starting",
            ServiceState::Ok => "ok",
            ServiceState::Degraded => "degraded",
            ServiceState::Error => "error",
            ServiceState::Stopping => "stopping",
        }
    }
}

/// Health of a service, at 10 Hz on `health/<service>`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::Health")]
pub struct Health {
    /// Header.
    pub header: Header,
    /// [`crate::NodeId`] of the service, as a number.
    pub node_id: u64,
    /// [`ServiceState`] as a number.
    pub state: u64,
    /// Service-specific flags (documented by each service).
    pub flags: u64,
    /// Service-specific counters (documented by each service).
    pub counters: [u64; 8],
    /// Inputs handled so far.
    pub messages_in: u64,
    /// Outputs sent so far.
    pub messages_out: u64,
    /// A short human-readable detail ("stale refs: holding").
    pub detail: Text,
}
message!(Health, "uam::Health", 384);

/// The simulator's clock, at 1 kHz of sim time.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::SimClock")]
pub struct SimClock {
    /// Header; `stamp_ns` equals `sim_ns`.
    pub header: Header,
    /// Simulated time since the start, ns.
    pub sim_ns: u64,
    /// Sim seconds per wall second.
    pub speed: f64,
    /// 1 while the simulation runs, 0 when it has ended.
    pub running: u64,
}
message!(SimClock, "uam::SimClock", 256);

/// Ground truth of the simulator (SITL only), with each mocap frame: what
/// the report scores against, never an input of the onboard services.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[type_name("uam::SimTruth")]
pub struct SimTruth {
    /// Header; `stamp_ns` is sim time.
    pub header: Header,
    /// True body position (ENU), m.
    pub body_position_w_m: [f64; 3],
    /// True body velocity (ENU), m/s.
    pub body_velocity_w_mps: [f64; 3],
    /// True body attitude, ZYX Euler, rad.
    pub body_rpy_rad: [f64; 3],
    /// Number of valid joints.
    pub joint_count: u64,
    /// True joint positions, rad.
    pub q_rad: [f64; MAX_JOINTS],
    /// True end-effector position (ENU), m.
    pub ee_position_w_m: [f64; 3],
    /// True target position (ENU), m.
    pub target_position_w_m: [f64; 3],
    /// True horizontal CoG offset of the arm from the body's vertical, m.
    pub cog_shift_m: f64,
    /// 1 once the gripper has closed on the object.
    pub grasped: u64,
    /// 1 while the gripper is closed (or closing).
    pub gripper_closed: u64,
    /// EE-to-target distance when the gripper closed, m (0 before).
    pub ee_error_at_grasp_m: f64,
    /// Sim time the gripper closed, ns (0 before).
    pub grasp_time_ns: u64,
    /// Autopilot mode as a [`FlightMode`] number.
    pub autopilot_mode: u64,
}
message!(SimTruth, "uam::SimTruth", 472);
