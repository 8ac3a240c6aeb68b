//! MAVLink setpoint forwarder of the UAM flight stack.
//!
//! This library is the bridge's pure core: plain structs that take the time
//! and the inputs and return the messages to send, so that every behaviour is
//! tested without sockets. The binary wires it to the IPC ports and a
//! [`uam_mavlink_link::MavLink`].
//!
//! | direction | topic / link | type | use |
//! |---|---|---|---|
//! | in | `plan/body_velocity` | `BodyVelocityRef` | → [`Reference`] → [`Bridge::on_reference`] |
//! | in | MAVLink | HEARTBEAT, LOCAL_POSITION_NED, ATTITUDE(_QUATERNION), ODOMETRY, COMMAND_ACK | [`Bridge::on_message`] |
//! | out | MAVLink | SET_POSITION_TARGET_LOCAL_NED, HEARTBEAT, COMMAND_LONG | [`Bridge::poll`] → [`Action`]s |
//! | out | `autopilot/state` | `AutopilotState` | from [`Bridge::autopilot`] (ENU/FLU) |
//! | out | `trace/hops` | `HopTrace` | after each [`Action::SendSetpoint`] |
//! | out | `health/mavlink-bridge` | `Health` | [`Bridge::status`], [`EngagementState::code`] |
//!
//! Safety behaviour:
//! - A reference younger than 100 ms (by its sample time) is forwarded; an
//!   older one gives zero velocity (hover); none for longer than the
//!   configured time (1 s) stops the stream so that the autopilot's own
//!   offboard-loss failsafe takes over.
//! - Every reference is checked again: non-finite ones are dropped, the rest
//!   clamped to the configured bounds.
//! - Setpoints stream (zero velocity until the planner speaks) before
//!   OFFBOARD is requested; OFFBOARD and arming are retried on timeout and
//!   refusal ([`engagement`]); HEARTBEAT at 1 Hz from the same loop; a lost
//!   autopilot heartbeat is flagged.

pub mod bridge;
pub mod config;
pub mod engagement;
pub mod setpoint;

pub use bridge::{Action, AutopilotView, Bridge, BridgeStats, BridgeStatus, Stamped};
pub use config::{BridgeConfig, VelocityLimits, ns_of_ms};
pub use engagement::{Engagement, EngagementConfig, EngagementState, EngagementStats};
pub use setpoint::{Checked, Decision, Reference, SetpointSource, check_reference, decide};

/// Errors of the bridge core.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BridgeError {
    /// A setting is out of range; the text says which.
    #[error("invalid MAVLink bridge configuration: {0}")]
    InvalidConfig(String),
}
