//! MAVLink pieces shared by the bridge and the simulator: PX4 modes, setpoints, the link.
//!
//! - [`px4`]: PX4's `custom_mode` encoding ([`Px4Mode`]).
//! - [`messages`]: builders of SET_POSITION_TARGET_LOCAL_NED (velocity + yaw
//!   rate from ENU), HEARTBEAT, COMMAND_LONG (DO_SET_MODE, ARM_DISARM,
//!   SET_MESSAGE_INTERVAL), COMMAND_ACK.
//! - [`telemetry`]: HEARTBEAT, LOCAL_POSITION_NED, ATTITUDE,
//!   ATTITUDE_QUATERNION, ODOMETRY and COMMAND_ACK into plain ENU/FLU structs.
//! - [`vision`]: external vision (the mocap body pose) as ODOMETRY, both
//!   ways, as PX4's EKF2 takes it.
//! - [`link`]: a MAVLink 2 link from a URL (`udpin:`, `udpout:`, `serial:`),
//!   optional signing, timeout receive, counted drops of garbage.
//! - [`provision`]: an autopilot's signing key set with `SETUP_SIGNING`.
//!
//! The emulated PX4-like autopilot that SITL and the tests fly against is
//! the simulation crate `uam-px4-emu` (`sim/px4-emu`), built on these codecs.
//!
//! Frames: the stack is ENU (world) / FLU (body); MAVLink is NED / FRD. Every
//! conversion goes through [`uam_kinematics::frames`].

pub mod link;
pub mod messages;
pub mod provision;
pub mod px4;
pub mod telemetry;
pub mod vision;

pub use mavlink;
pub use mavlink::MavHeader;
pub use mavlink::dialects::common::MavMessage;

pub use link::{
    Endpoint, LinkConfig, LinkStats, MavLink, SigningSettings, check_key_file_mode,
    load_signing_key,
};
pub use messages::{Target, VelocitySetpoint};
pub use px4::Px4Mode;
pub use telemetry::{Telemetry, parse_telemetry};
pub use vision::{VisionPose, parse_vision_odometry, vision_odometry};

/// Errors of the MAVLink link library.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The link URL is not `udpin:<host>:<port>`, `udpout:<host>:<port>` or `serial:<device>:<baud>`.
    #[error("invalid MAVLink URL {url:?}: {reason}")]
    InvalidUrl {
        /// The URL given.
        url: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A socket, device or file operation failed.
    #[error("{context}: {cause}")]
    Io {
        /// What was being done.
        context: String,
        /// The OS error (in the message, not repeated as the error's source).
        cause: std::io::Error,
    },
    /// The signing key file is not 32 raw bytes or 64 hex characters.
    #[error("invalid signing key: {0}")]
    SigningKey(String),
    /// The signing key file is open to other users, or owned by another user.
    #[error("signing key {}: {reason}", path.display())]
    KeyFileMode {
        /// The key file.
        path: std::path::PathBuf,
        /// What is wrong with its mode or owner.
        reason: String,
    },
    /// A message could not be encoded.
    #[error("encoding a MAVLink message: {0}")]
    Encode(String),
    /// The peer did not answer as expected in time; the text says what was awaited.
    #[error("{0}")]
    NoAnswer(String),
}
