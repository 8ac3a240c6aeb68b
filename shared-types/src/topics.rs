//! Topic names bound to their message types: the one place that says
//! "topic X carries type T" (DESIGN.md §2).

use crate::{
    AutopilotState, BodyVelocityRef, GripperCmd, Health, HopTrace, JointState, JointVelocityRef,
    Message, MocapPose, PlannerStatus, SimClock, SimTruth, UamState,
};
use std::borrow::Cow;
use std::marker::PhantomData;

/// A topic: a name under the stack's prefix, bound to the message type it carries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topic<T: Message> {
    name: Cow<'static, str>,
    single_publisher: bool,
    _msg: PhantomData<fn() -> T>,
}

impl<T: Message> Topic<T> {
    /// A topic with a fixed name.
    pub const fn new(name: &'static str) -> Self {
        Topic {
            name: Cow::Borrowed(name),
            single_publisher: false,
            _msg: PhantomData,
        }
    }

    /// An actuator topic: it admits a single publisher, so that no second
    /// planner or foreign client can command the vehicle next to the one
    /// that runs. Every side of the topic must open it with this limit.
    pub const fn actuator(name: &'static str) -> Self {
        Topic {
            name: Cow::Borrowed(name),
            single_publisher: true,
            _msg: PhantomData,
        }
    }

    /// A topic with a name made at run time (`health/<service>`).
    pub fn owned(name: String) -> Self {
        Topic {
            name: Cow::Owned(name),
            single_publisher: false,
            _msg: PhantomData,
        }
    }

    /// True for an actuator topic ([`Topic::actuator`]): one publisher at most.
    pub fn single_publisher(&self) -> bool {
        self.single_publisher
    }

    /// The topic name, without the stack's prefix (`mocap/body`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The iceoryx2 type name of the carried message.
    pub fn type_name(&self) -> &'static str {
        T::TYPE_NAME
    }
}

/// Body pose from motion capture, 120 Hz.
pub const MOCAP_BODY: Topic<MocapPose> = Topic::new("mocap/body");
/// Target pose from motion capture, 120 Hz.
pub const MOCAP_TARGET: Topic<MocapPose> = Topic::new("mocap/target");
/// Measured joint state, each bus cycle (100 Hz).
pub const ARM_JOINT_STATE: Topic<JointState> = Topic::new("arm/joint_state");
/// Autopilot telemetry in ENU/FLU, 50 Hz.
pub const AUTOPILOT_STATE: Topic<AutopilotState> = Topic::new("autopilot/state");
/// Fused UAM state, per body mocap sample.
pub const STATE: Topic<UamState> = Topic::new("state");
/// Body-velocity reference, per state; a single publisher.
pub const PLAN_BODY_VELOCITY: Topic<BodyVelocityRef> = Topic::actuator("plan/body_velocity");
/// Joint-rate reference, per state; a single publisher.
pub const PLAN_JOINT_VELOCITY: Topic<JointVelocityRef> = Topic::actuator("plan/joint_velocity");
/// Gripper command, on change and at 2 Hz; a single publisher.
pub const PLAN_GRIPPER: Topic<GripperCmd> = Topic::actuator("plan/gripper");
/// Planner status, per state.
pub const PLAN_STATUS: Topic<PlannerStatus> = Topic::new("plan/status");
/// Final traces of the sinks, per sink write.
pub const TRACE_HOPS: Topic<HopTrace> = Topic::new("trace/hops");
/// The simulator's clock, 1 kHz of sim time.
pub const SIM_CLOCK: Topic<SimClock> = Topic::new("sim/clock");

/// The simulator's ground truth (SITL only), with each mocap frame.
pub const SIM_TRUTH: Topic<SimTruth> = Topic::new("sim/truth");

/// The health topic of a service (`health/estimator`, ...), 10 Hz.
pub fn health(service: &str) -> Topic<Health> {
    Topic::owned(format!("health/{service}"))
}

/// The services that publish health, by the name used in their topic.
pub const SERVICES: [&str; 5] = [
    "estimator",
    "planner",
    "arm-driver",
    "mavlink-bridge",
    "simulator",
];

/// The names and type names of every fixed topic, for tools that list or
/// record them.
pub const ALL: [(&str, &str); 12] = [
    ("mocap/body", MocapPose::TYPE_NAME),
    ("mocap/target", MocapPose::TYPE_NAME),
    ("arm/joint_state", JointState::TYPE_NAME),
    ("autopilot/state", AutopilotState::TYPE_NAME),
    ("state", UamState::TYPE_NAME),
    ("plan/body_velocity", BodyVelocityRef::TYPE_NAME),
    ("plan/joint_velocity", JointVelocityRef::TYPE_NAME),
    ("plan/gripper", GripperCmd::TYPE_NAME),
    ("plan/status", PlannerStatus::TYPE_NAME),
    ("trace/hops", HopTrace::TYPE_NAME),
    ("sim/clock", SimClock::TYPE_NAME),
    ("sim/truth", SimTruth::TYPE_NAME),
];
