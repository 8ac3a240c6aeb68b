//! The crate's error type.

/// Every error this crate returns.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An emulator setting is out of range or inconsistent (empty ids, a
    /// broadcast or master id among the servos, bad MIT ranges).
    #[error("invalid emulator configuration: {0}")]
    Config(String),
    /// Opening the pseudo-terminal or starting the thread failed (the cause
    /// is in the message, not repeated as the error's source).
    #[error("I/O: {0}")]
    Io(std::io::Error),
}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error::Io(e)
    }
}

impl From<nix::Error> for Error {
    fn from(e: nix::Error) -> Self {
        Error::Io(std::io::Error::from(e))
    }
}

/// Result with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
