//! A SITL run's recording: every message of every topic, as received by the
//! launcher, with its monotonic receive time.

use std::collections::BTreeMap;
use uam_msgs::*;

/// One recorded message and the launcher's `CLOCK_MONOTONIC` at reception.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rec<T> {
    /// Monotonic receive time, ns.
    pub log_ns: u64,
    /// The message.
    pub msg: T,
}

/// Every topic of a run, in order of reception.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// `mocap/body`.
    pub mocap_body: Vec<Rec<MocapPose>>,
    /// `mocap/target`.
    pub mocap_target: Vec<Rec<MocapPose>>,
    /// `arm/joint_state`.
    pub joint_state: Vec<Rec<JointState>>,
    /// `autopilot/state`.
    pub autopilot: Vec<Rec<AutopilotState>>,
    /// `state`.
    pub state: Vec<Rec<UamState>>,
    /// `plan/body_velocity`.
    pub body_ref: Vec<Rec<BodyVelocityRef>>,
    /// `plan/joint_velocity`.
    pub joint_ref: Vec<Rec<JointVelocityRef>>,
    /// `plan/gripper`.
    pub gripper: Vec<Rec<GripperCmd>>,
    /// `plan/status`.
    pub status: Vec<Rec<PlannerStatus>>,
    /// `trace/hops`.
    pub hops: Vec<Rec<HopTrace>>,
    /// `sim/clock` (sampled: readers poll it).
    pub clock: Vec<Rec<SimClock>>,
    /// `sim/truth`.
    pub truth: Vec<Rec<SimTruth>>,
    /// `health/<service>`, by service.
    pub health: BTreeMap<String, Vec<Rec<Health>>>,
}

impl Recording {
    /// Number of messages recorded.
    pub fn len(&self) -> usize {
        self.mocap_body.len()
            + self.mocap_target.len()
            + self.joint_state.len()
            + self.autopilot.len()
            + self.state.len()
            + self.body_ref.len()
            + self.joint_ref.len()
            + self.gripper.len()
            + self.status.len()
            + self.hops.len()
            + self.clock.len()
            + self.truth.len()
            + self.health.values().map(Vec::len).sum::<usize>()
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
