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
    ($t:ident, $name:literal, $size:literal, version $v:literal) => {
        impl Message for $t {
            const TYPE_NAME: &'static str = $name;
            const LAYOUT_VERSION: u32 = $v;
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
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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
    /// 1 when the gripper is commanded closed (the driver took a fresh
    /// close command; not a measurement).
    pub gripper_closed: u64,
    /// 1 when a gripper servo is configured on the arm's bus; 0 (an AK bus,
    /// or none in the airframe) means the gripper fields below are never
    /// measured and `gripper_holding` is always 0.
    pub gripper_configured: u64,
    /// 1 when the gripper servo answered in this cycle (its position and
    /// current are measured); 0 otherwise (they are the last good values).
    pub gripper_ok: u64,
    /// Measured gripper servo angle, rad (tick 2048 = 0).
    pub gripper_position_rad: f64,
    /// Measured gripper current, mA (Present Current; signed).
    pub gripper_current_ma: f64,
    /// 1 while the gripper holds something: commanded closed, its position
    /// stopped short of closed and its current at the limit for a few
    /// cycles in a row, every one of them measured.
    pub gripper_holding: u64,
}
message!(JointState, "uam::JointState", 488, version 2);

crate::wire_enum! {
    /// Flight mode of the autopilot, as the bridge decodes it.
    #[derive(Default)]
    pub enum FlightMode {
        /// Not known (no heartbeat yet, or a mode this stack does not name).
        #[default]
        Unknown = 0 => "unknown",
        /// Manual or stabilised flight.
        Manual = 1 => "manual",
        /// Position control by the pilot.
        Position = 2 => "position",
        /// Hold (PX4 AUTO.LOITER): the autopilot's own failsafe hover.
        Hold = 3 => "hold",
        /// Offboard: the autopilot follows this stack's setpoints.
        Offboard = 4 => "offboard",
        /// Landing.
        Land = 5 => "land",
    }
}

impl FlightMode {
    /// The mode of a raw value; unknown values read as `Unknown`.
    pub fn from_u64(v: u64) -> FlightMode {
        FlightMode::try_from(v).unwrap_or(FlightMode::Unknown)
    }
}

crate::wire_enum! {
    /// PX4's landed state (EXTENDED_SYS_STATE `landed_state`), with
    /// MAVLink's `MAV_LANDED_STATE` numbers.
    #[derive(Default)]
    pub enum LandedState {
        /// Not known (`MAV_LANDED_STATE_UNDEFINED`, or none received yet).
        #[default]
        Unknown = 0 => "unknown",
        /// On the ground: PX4's land detector says landed (always so while disarmed).
        OnGround = 1 => "on_ground",
        /// In the air.
        InAir = 2 => "in_air",
        /// Taking off (in the air, in an AUTO takeoff).
        Takeoff = 3 => "takeoff",
        /// Landing (in the air, in an AUTO landing).
        Landing = 4 => "landing",
    }
}

impl LandedState {
    /// The state of a raw value; unknown values read as `Unknown`.
    pub fn from_u64(v: u64) -> LandedState {
        LandedState::try_from(v).unwrap_or(LandedState::Unknown)
    }
}

/// Autopilot telemetry, converted to ENU/FLU by the MAVLink bridge.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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
    /// When the last HEARTBEAT itself was received, ns (0: none yet). `armed`
    /// is as of this time; CURRENT_MODE and the header's telemetry stamp do
    /// not refresh it.
    pub heartbeat_rx_ns: u64,
    /// PX4's landed state from EXTENDED_SYS_STATE, [`LandedState`] as a number.
    pub landed_state: u64,
    /// When that EXTENDED_SYS_STATE was received, ns (0: none yet).
    pub landed_rx_ns: u64,
}
message!(AutopilotState, "uam::AutopilotState", 400, version 2);

bitflags::bitflags! {
    /// Reasons a [`UamState`] is invalid or degraded, the bits of
    /// [`UamState::invalid_reasons`] ([`UamState::reasons`]).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub struct InvalidReasons: u64 {
        /// No body mocap yet, or older than its timeout.
        const BODY_STALE = 1 << 0;
        /// No target mocap yet, or older than its timeout. Not fatal while the
        /// joint state reports the gripper closed: the object is in the gripper,
        /// its marker is often hidden, and the target pose follows the EE.
        const TARGET_STALE = 1 << 1;
        /// No joint state yet, or older than its timeout.
        const JOINTS_STALE = 1 << 2;
        /// No autopilot state, or older than its timeout (attitude from mocap).
        const AUTOPILOT_STALE = 1 << 3;
        /// An input held a non-finite number.
        const NON_FINITE = 1 << 4;
        /// The last body sample jumped beyond the gate and was rejected.
        const BODY_OUTLIER = 1 << 5;
        /// The last target sample jumped beyond the gate and was rejected.
        const TARGET_OUTLIER = 1 << 6;
        /// The joint state reports fewer joints than the airframe has.
        const JOINT_COUNT = 1 << 7;
        /// The last sample of an input was stamped more than
        /// [`crate::stamp::FUTURE_MARGIN_NS`] ahead of the estimator's clock and
        /// was dropped (not fatal by itself: the input goes stale if it goes on).
        const FUTURE_STAMP = 1 << 8;
    }
}

impl InvalidReasons {
    /// Reasons that make a state unusable for planning. Autopilot staleness,
    /// a rejected outlier and a dropped future-stamped sample only degrade
    /// it (mocap attitude and filter prediction stand in); target staleness
    /// does not count while the gripper holds the target.
    pub const FATAL: InvalidReasons = InvalidReasons::BODY_STALE
        .union(InvalidReasons::TARGET_STALE)
        .union(InvalidReasons::JOINTS_STALE)
        .union(InvalidReasons::NON_FINITE)
        .union(InvalidReasons::JOINT_COUNT);

    /// The lower-case names of the reasons set (`body_stale`, ...), lowest
    /// bit first; bits that name no reason are left out.
    pub fn names(self) -> impl Iterator<Item = String> {
        self.iter_names().map(|(n, _)| n.to_ascii_lowercase())
    }
}

/// Writes the names of the reasons set, comma-separated (`body_stale,joints_stale`).
impl core::fmt::Display for InvalidReasons {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        use core::fmt::Write as _;
        // Lower-cased as written: no allocation (a health detail is
        // formatted on every state).
        for (i, (n, _)) in self.iter_names().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            for c in n.chars() {
                f.write_char(c.to_ascii_lowercase())?;
            }
        }
        Ok(())
    }
}

/// The fused state of the UAM, published on each body mocap sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[type_name("uam::UamState")]
pub struct UamState {
    /// Header; `stamp_ns` is the body mocap sample time.
    pub header: Header,
    /// 1 when the state can be planned on (no reason of [`InvalidReasons::FATAL`]).
    pub valid: u64,
    /// Bits of [`InvalidReasons`].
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
    /// 1 while the arm driver reports the gripper holding something (from
    /// the joint state: measured, see `JointState::gripper_holding`).
    pub gripper_holding: u64,
    /// 1 when the arm's bus has a gripper servo that measures the hold
    /// (`JointState::gripper_configured`); 0: nothing confirms a grasp.
    pub gripper_configured: u64,
}
message!(UamState, "uam::UamState", 624, version 2);

impl UamState {
    /// [`UamState::invalid_reasons`] as [`InvalidReasons`] (bits that name
    /// no reason are kept).
    pub fn reasons(&self) -> InvalidReasons {
        InvalidReasons::from_bits_retain(self.invalid_reasons)
    }
}

/// Body-velocity reference of the planner, in the world frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[type_name("uam::GripperCmd")]
pub struct GripperCmd {
    /// Header.
    pub header: Header,
    /// 1 to close, 0 to open.
    pub close: u64,
}
message!(GripperCmd, "uam::GripperCmd", 240);

crate::wire_enum! {
    /// Mission phase of the planner.
    #[derive(Default)]
    pub enum Phase {
        /// Waiting for the first valid state.
        #[default]
        Init = 0 => "init",
        /// Hold the EE setpoint while minimising the CoG shift.
        Steady = 1 => "steady",
        /// Track the moving target.
        Approach = 2 => "approach",
        /// Close the gripper once the EE stayed within tolerance.
        Grasp = 3 => "grasp",
        /// Rise by the configured height.
        Disengage = 4 => "disengage",
        /// Hold the final pose.
        Hold = 5 => "hold",
    }
}

impl Phase {
    /// The phase of a raw value; unknown values read as `Init`.
    pub fn from_u64(v: u64) -> Phase {
        Phase::try_from(v).unwrap_or(Phase::Init)
    }
}

crate::wire_enum! {
    /// Why the planner did not publish references (`PlannerStatus::skip_reason`).
    #[derive(Default)]
    pub enum SkipReason {
        /// References were published.
        #[default]
        None = 0 => "none",
        /// The state was flagged invalid by the estimator.
        StateInvalid = 1 => "state invalid",
        /// The state was older than the staleness timeout.
        StateStale = 2 => "state stale",
        /// The solver failed.
        SolverFailed = 3 => "solver failed",
        /// The solution was not finite or broke a bound beyond tolerance.
        BadSolution = 4 => "bad solution",
        /// No state arrived for longer than the staleness timeout.
        NoState = 5 => "no state",
        /// The state was stamped more than [`crate::stamp::FUTURE_MARGIN_NS`]
        /// ahead of the planner's clock.
        StateFuture = 6 => "state stamped in the future",
    }
}

crate::wire_enum! {
    /// Planner mode of a [`PlannerStatus`] (`mode`); the names are the
    /// configuration's `planner.mode` values.
    pub enum PlanMode {
        /// The paper's HQP with the soft joint-limit task.
        Paper = 0 => "paper",
        /// HQP with joint limits also turned into velocity bounds.
        HardLimits = 1 => "hard-limits",
        /// Baseline: one weighted QP over all tasks.
        Weighted = 2 => "weighted",
        /// Baseline: null-space projection, no bounds.
        Nsb = 3 => "nsb",
    }
}

crate::wire_enum! {
    /// Solver backend that produced a [`PlannerStatus`]'s answer (`backend`).
    pub enum Backend {
        /// Clarabel, level by level.
        Clarabel = 0 => "clarabel",
        /// The native hierarchical active-set solver.
        Native = 1 => "native",
        /// One weighted QP.
        Weighted = 2 => "weighted",
        /// Null-space projection.
        Nsb = 3 => "nsb",
    }
}

/// Planner status: phase, per-level residuals, active bounds, solve time.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[type_name("uam::PlannerStatus")]
pub struct PlannerStatus {
    /// Header; carries the trace of the state it answers.
    pub header: Header,
    /// [`Phase`] as a number.
    pub phase: u64,
    /// 1 when references were published for this state.
    pub published: u64,
    /// [`SkipReason`] as a number ([`SkipReason::None`] when published).
    pub skip_reason: u64,
    /// [`PlanMode`] as a number.
    pub mode: u64,
    /// [`Backend`] that produced the answer, as a number.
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

impl PlannerStatus {
    /// [`PlannerStatus::skip_reason`] as a [`SkipReason`].
    pub fn skip(&self) -> Result<SkipReason, crate::UnknownValue> {
        SkipReason::try_from(self.skip_reason)
    }
}

/// Published by a sink (arm driver after the bus write, MAVLink bridge after
/// the UDP send): the final trace and the on-the-wire time.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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

crate::wire_enum! {
    /// Life-cycle state of a service ([`Health::state`]).
    #[derive(Default)]
    pub enum ServiceState {
        /// Starting up.
        #[default]
        Starting = 0 => "starting",
        /// Running normally.
        Ok = 1 => "ok",
        /// Running, but an input or a device is missing or faulty.
        Degraded = 2 => "degraded",
        /// Not able to do its job.
        Error = 3 => "error",
        /// Shutting down.
        Stopping = 4 => "stopping",
    }
}

impl ServiceState {
    /// The state of a raw value; unknown values read as `Error`.
    pub fn from_u64(v: u64) -> ServiceState {
        ServiceState::try_from(v).unwrap_or(ServiceState::Error)
    }
}

/// Health of a service, at 10 Hz on `health/<service>`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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
    /// Service-specific counters: the struct of [`crate::counters`] named
    /// after the service, by slot ([`crate::counters::names`]).
    pub counters: [u64; crate::counters::SLOTS],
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
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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
    /// 1 while the autopilot is armed.
    pub armed: u64,
    /// 1 once the object has left the opened gripper away from its support
    /// (it then falls to the platform or to the floor).
    pub object_dropped: u64,
    /// Velocity of the last setpoint the autopilot received on the wire,
    /// converted to ENU, m/s (zero before any).
    pub wire_velocity_w_mps: [f64; 3],
    /// Yaw rate of that setpoint, rad/s (ENU, positive counter-clockwise).
    pub wire_yaw_rate_radps: f64,
    /// Sim time the autopilot received that setpoint, ns (0: none yet).
    pub wire_setpoint_ns: u64,
    /// Arm, disarm and mode commands the autopilot received from the
    /// companion, counted since the start.
    pub companion_commands: u64,
    /// Goal position of each joint's servo, in joint space, rad.
    pub servo_goal_rad: [f64; MAX_JOINTS],
    /// Bit `i` set while joint `i`'s servo has torque on (AK: in MIT mode).
    pub servo_torque_mask: u64,
    /// Sim time the autopilot's current mode first went out on the link
    /// (HEARTBEAT or CURRENT_MODE), ns (0: not yet): from then on the
    /// companion can know it.
    pub mode_announced_ns: u64,
}
message!(SimTruth, "uam::SimTruth", 616);
