//! The crate's error type.

use uam_mavlink_link::LinkError;

/// Every error this crate returns.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The autopilot's MAVLink link could not be opened.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The autopilot's thread could not be started (the cause is in the
    /// message, not repeated as the error's source).
    #[error("starting the emulated autopilot: {0}")]
    Spawn(std::io::Error),
}

/// Result with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
