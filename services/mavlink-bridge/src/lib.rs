//! MAVLink setpoint forwarder of the UAM flight stack.
//!
//! This library is the bridge's pure core: plain structs that take the time
//! and the inputs and return the messages to send, so that every behaviour is
//! tested without sockets. The binary `uam-mavlink-bridge` wires it to the IPC
//! ports and a [`uam_mavlink_link::MavLink`] ([`stack`] holds the conversions
//! to and from the stack's messages, [`BridgeConfig::from_airframe`] and
//! [`link_config`] the settings).
//!
//! | direction | topic / link | type | use |
//! |---|---|---|---|
//! | in | `plan/body_velocity` | `BodyVelocityRef` | → [`Reference`] → [`Bridge::on_reference`] |
//! | in | `mocap/body` | `MocapPose` | → [`vision::BodySample`] → [`VisionForwarder::on_sample`] |
//! | in | MAVLink | HEARTBEAT, LOCAL_POSITION_NED, ATTITUDE(_QUATERNION), ODOMETRY, COMMAND_ACK | [`Bridge::on_message`] |
//! | out | MAVLink | SET_POSITION_TARGET_LOCAL_NED, HEARTBEAT, COMMAND_LONG | [`Bridge::poll`] → [`Action`]s |
//! | out | MAVLink | ODOMETRY (external vision: the mocap body pose) | [`vision`], [`uam_mavlink_link::vision_odometry`] |
//! | out | `autopilot/state` | `AutopilotState` | [`stack::autopilot_state`] (ENU/FLU), at `rates.autopilot_hz` when new telemetry arrived |
//! | out | `trace/hops` | `HopTrace` | [`stack::HopTracer`]: at the first send of each forwarded reference |
//! | out | `health/mavlink-bridge` | `Health` | see below |
//!
//! Health: state `Ok` when engaged with a live autopilot, `Degraded`
//! otherwise; detail [`stack::health_detail`] (engagement state, `port=` of
//! the local UDP socket); flags [`stack::health_flags`] (bits 0–7 the
//! [`EngagementState::code`], bit 8 autopilot lost, bit 9 streaming, bit 10
//! future-stamped references seen, bit 11 override latched);
//! counters [`uam_msgs::counters::MavlinkBridge`] ([`stack::health_counters`]),
//! in slot order: garbage datagrams (no valid MAVLink frame), frames
//! dropped (bad signature or undecodable payload), setpoints forwarding a
//! fresh reference, hover (zero) setpoints, references rejected
//! (non-finite, or stamped in the future), references clamped to the
//! bounds, COMMAND_ACKs received from the autopilot, link send errors and
//! received messages dropped on a full queue.
//!
//! `messages_in` counts references and MAVLink messages received,
//! `messages_out` MAVLink messages sent.
//!
//! Safety behaviour:
//! - Only authenticated MAVLink counts: the link signs every frame and
//!   drops unsigned, wrongly signed and replayed ones (MAVLink 2 signing,
//!   [`link_config`]; the shipped airframe requires a 0600 key file, only
//!   a serial link may be explicitly unsigned). The drops are counted
//!   (`bad-signature=N` in the health detail, counter `dropped_frames`); a
//!   `udpin` link replies only to an accepted frame of the configured
//!   autopilot's ids. An unauthenticated frame never changes engagement,
//!   armed state or where setpoints go.
//! - A stopping bridge (SIGTERM, any end of its loop) sends a zero-velocity
//!   setpoint first ([`Bridge::stop_setpoint`]), so that PX4 holds until
//!   its offboard-loss failsafe.
//! - Authority stays with the pilot: by default the bridge sends no mode or
//!   arm command. It streams whenever the planner publishes (zero velocity
//!   while the planner holds) so that PX4 accepts the pilot's switch to
//!   OFFBOARD. Bench keys `mavlink.request_offboard`/`request_arm` let it
//!   ask; then any change it did not ask for latches an override, persisted
//!   in [`uam_config::override_latch`] and cleared only by an operator
//!   (`uam override clear`).
//! - A COMMAND_ACK counts only when addressed to this stack and answering a
//!   request in flight.
//! - A reference younger than 100 ms (by its sample time) is forwarded; an
//!   older one gives zero velocity (hover); none for longer than the
//!   configured time (1 s) stops the stream so that the autopilot's own
//!   offboard-loss failsafe takes over. A reference stamped more than
//!   [`uam_msgs::stamp::FUTURE_MARGIN_NS`] in the future is invalid: dropped,
//!   counted (counter 4, flag bit 10, `future-refs=` in the detail), and never
//!   the "last reference".
//! - Every reference is checked again: non-finite ones are dropped, the rest
//!   clamped to the configured bounds.
//! - External vision: each tracked, finite, fresh (`timeouts.mocap_ms`),
//!   not future-stamped `mocap/body` sample goes to the autopilot as
//!   ODOMETRY (`MAV_FRAME_LOCAL_FRD`, `MAV_ESTIMATOR_TYPE_VISION`), at most
//!   at `mavlink.odometry_rate_hz`; the reset counter goes up when the track
//!   restarts ([`vision`]). Without it PX4 has no position indoors.
//! - Bench only: setpoints stream before OFFBOARD is requested; OFFBOARD
//!   and arming are retried on timeout and refusal ([`engagement`]).
//!   HEARTBEAT at 1 Hz from the same loop; a lost autopilot heartbeat is
//!   flagged.

pub mod bridge;
pub mod config;
pub mod engagement;
pub mod link_watch;
pub mod setpoint;
pub mod stack;
pub mod stack_health;
pub mod vision;

pub use bridge::{Action, AutopilotView, Bridge, BridgeStats, BridgeStatus, Stamped};
pub use config::{BridgeConfig, VelocityLimits, link_config, ns_of_ms, vision_config};
pub use engagement::{Engagement, EngagementConfig, EngagementState, EngagementStats};
pub use setpoint::{Checked, Decision, Reference, SetpointSource, check_reference, decide};
pub use vision::{BodySample, VisionConfig, VisionForwarder, VisionStats, VisionVerdict};

/// Errors of the bridge core.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BridgeError {
    /// A setting is out of range; the text says which.
    #[error("invalid MAVLink bridge configuration: {0}")]
    InvalidConfig(String),
    /// The signing key file could not be read or is malformed; the text says why.
    #[error("MAVLink signing: {0}")]
    Signing(String),
}
