//! State estimation service of the UAM flight stack (`uam-estimator`).
//!
//! Fuses motion capture (body and target), the arm's joint states and the
//! autopilot's attitude into one [`uam_msgs::UamState`] per body mocap sample.
//!
//! | direction | topic | type | use |
//! |---|---|---|---|
//! | in | `mocap/body` | `MocapPose` | body track; each sample produces a state |
//! | in | `mocap/target` | `MocapPose` | target track (ẋ_t of Eq. 8) |
//! | in | `arm/joint_state` | `JointState` | q, q̇, gripper; EE pose by FK |
//! | in | `autopilot/state` | `AutopilotState` | roll and pitch while fresh |
//! | out | `state` | `UamState` | per body sample, the body sample's trace plus this hop |
//! | out | `health/estimator` | `Health` | counters below, 10 Hz |
//!
//! - Body and target: a constant-velocity Kalman filter per axis
//!   ([`filter::CvFilter`]) for x, y, z and yaw; yaw is filtered on the
//!   wrapped innovation, so a crossing of ±π is seamless.
//! - A position farther than the gate (`estimator.gate_m`) from the
//!   prediction is rejected and counted; after `reset_after_outliers`
//!   consecutive outliers the track restarts on the measurement.
//! - Untracked mocap frames and dropouts shorter than the mocap timeout are
//!   bridged by prediction; longer ones make the state invalid
//!   (`InvalidReasons::BODY_STALE`/`TARGET_STALE`).
//! - Roll and pitch come from the autopilot while its state is fresh, from
//!   mocap otherwise (`InvalidReasons::AUTOPILOT_STALE`, not fatal).
//! - Every input's stamp goes through [`uam_msgs::stamp::check`] against the
//!   service clock at reception: one more than the future margin ahead is
//!   dropped, counted and flagged (`InvalidReasons::FUTURE_STAMP`, not fatal by
//!   itself), and never becomes the stamp later samples are ordered against.
//! - From the grasp on (the joint state reports the gripper closed) the
//!   target is in the gripper: while its marker is lost the target pose
//!   follows the EE at the last seen offset, and `TARGET_STALE` is not fatal.
//!
//! Health: `Error` while no body mocap arrived within the mocap timeout,
//! `Degraded` while the state is invalid or an input was future-stamped, `Ok`
//! otherwise
//! ([`Estimator::health`]). Counters: [`uam_msgs::counters::Estimator`]
//! (from [`Counters::health`]), by slot: outliers, non-finite drops,
//! future-stamped drops, invalid states, out-of-order drops, untracked
//! frames, track restarts, body samples before the clock.

pub mod filter;
mod fusion;

pub use filter::{CvFilter, Track, TrackEstimate, TrackParams, Update};
pub use fusion::{Counters, Estimator, EstimatorParams, reasons_text};

#[cfg(test)]
mod tests;
