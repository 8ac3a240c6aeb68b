//! HQP planning service of the UAM flight stack (`uam-planner`).
//!
//! On each valid state: the mission phase machine ([`Mission`]: steady →
//! approach → grasp → disengage → hold, parameters from the scenario), then
//! the paper's three-level HQP through the `hqp` crate ([`tasks::build`]:
//! level 1 EE tracking, Eq. 7–8, on the phase's rows; level 2 joint-limit
//! avoidance, Eq. 9–12; level 3 CoG alignment, Eq. 13–18, damped near its
//! minimum; a regularising last level `min ‖ξ‖²`; the box of ξ_c), then the
//! references. [`Planner::step`] is the whole cycle, without IPC.
//!
//! | direction | topic | type | when |
//! |---|---|---|---|
//! | in | `state` | `UamState` | per body mocap sample |
//! | out | `plan/body_velocity` | `BodyVelocityRef` | per valid, fresh state |
//! | out | `plan/joint_velocity` | `JointVelocityRef` | per valid, fresh state |
//! | out | `plan/gripper` | `GripperCmd` | closed: from the grasp on, on change and at `rates.gripper_hz` (never an open by default) |
//! | out | `plan/status` | `PlannerStatus` | per state; `SkipReason::NoState` at 10 Hz when none arrives |
//! | out | `health/planner` | `Health` | 10 Hz; counters [`uam_msgs::counters::Planner`] ([`tally`]) |
//!
//! A cycle that cannot plan (an invalid or stale state, older than
//! `timeouts.state_ms`; a failed solve or a bad answer) pauses the mission
//! and sends zero references stamped at once ([`FLAG_SAFETY_HOLD`]), so that
//! the vehicle hovers and the arm holds without waiting for the drivers'
//! reference timeout; the status carries the `skip` reason. A state stamped
//! in the future produces no actuator message. Modes
//! (`planner.mode`): `paper` (soft joint limits, level 2), `hard-limits`
//! (also position-dependent joint-rate bounds), `weighted` and `nsb`
//! baselines; the NSB answer is not clamped, its bound violations are
//! flagged ([`FLAG_BOX_VIOLATED`]) and left to the drivers.
//!
//! Steady phase: hold the EE position and yaw captured at the first valid
//! state; the pitch row is left out (with it held, the CoG cannot come under
//! the body). Approach: track the target's grasp pose and velocity with the
//! approach rows, yaw at the captured value.

mod mission;
pub mod params;
mod planner;
pub mod resume;
pub mod tasks;

pub use mission::{GRIP_REPORT_TIMEOUT_S, GRIP_SETTLE_S, Goal, Mission, MissionState};
pub use params::{PhaseParams, PlannerParams};
pub use planner::{
    FLAG_AUTOPILOT_HOLD, FLAG_AUTOPILOT_STALE, FLAG_BOX_VIOLATED, FLAG_EE_NEAR_SINGULAR,
    FLAG_GRASP_NOT_CONFIRMED, FLAG_INACCURATE, FLAG_SAFETY_HOLD, Output, Planner, StageTimes,
    autopilot_engaged, backend_kind, backend_number, health_of, tally,
};

/// Errors of the planner core.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// The kinematic model or a state's joints are unusable (the cause is
    /// in the message, not repeated as the error's source).
    #[error("kinematics: {0}")]
    Kinematics(uam_kinematics::KinematicsError),
    /// The problem handed to the HQP is malformed (the cause is in the
    /// message, not repeated as the error's source).
    #[error("hqp: {0}")]
    Hqp(hqp::Error),
    /// The airframe and scenario do not fit together.
    #[error("configuration: {0}")]
    Config(String),
}

impl From<uam_kinematics::KinematicsError> for PlannerError {
    fn from(e: uam_kinematics::KinematicsError) -> Self {
        PlannerError::Kinematics(e)
    }
}

impl From<hqp::Error> for PlannerError {
    fn from(e: hqp::Error) -> Self {
        PlannerError::Hqp(e)
    }
}

#[cfg(test)]
mod tests;
