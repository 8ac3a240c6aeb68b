//! The crate's error type.

use std::time::Duration;

/// Every error this crate returns.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A received packet's checksum did not match its contents.
    #[error("CRC mismatch: packet says {received:#06x}, computed {computed:#06x}")]
    Crc {
        /// The CRC carried by the packet.
        received: u16,
        /// The CRC computed over the received bytes.
        computed: u16,
    },
    /// A frame or packet was structurally invalid (bad length, bad field, bad stuffing).
    #[error("malformed frame: {0}")]
    Malformed(&'static str),
    /// A packet or frame to be encoded does not fit the protocol's limits.
    #[error("cannot encode: {0}")]
    Encode(&'static str),
    /// A command value was NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
    /// A configuration value is out of range or inconsistent.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// The number of values passed does not match the number of joints.
    #[error("expected {expected} values, got {got}")]
    Count {
        /// Number of joints on the bus.
        expected: usize,
        /// Number of values given.
        got: usize,
    },
    /// No device answered within the timeout.
    #[error("no answer within {0:?}")]
    Timeout(Duration),
    /// None of the configured servos answered at start-up.
    #[error("no servo answered (ids {0:?})")]
    NoServo(Vec<u32>),
    /// The SLCAN adapter replied with an error (BEL).
    #[error("SLCAN adapter rejected a command")]
    AdapterRejected,
    /// The device is held open exclusively by another process (a second
    /// driver on the same port).
    #[error("{0} is in use by another process (opened exclusively)")]
    Busy(String),
    /// Opening or configuring a serial port failed (the cause is in the
    /// message, not repeated as the error's source).
    #[error("serial port: {0}")]
    Serial(serialport::Error),
    /// An operating-system I/O error (read, write, poll, pty, CAN socket;
    /// the cause is in the message, not repeated as the error's source).
    #[error("I/O: {0}")]
    Io(std::io::Error),
}

impl From<serialport::Error> for Error {
    fn from(e: serialport::Error) -> Self {
        Error::Serial(e)
    }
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

impl Error {
    /// True for failures of the device itself (I/O, the serial port): the
    /// device may have gone away, and reopening it is the remedy. Protocol
    /// errors (CRC, timeouts, bad frames) are not.
    pub fn is_device_error(&self) -> bool {
        matches!(self, Error::Io(_) | Error::Serial(_))
    }
}

/// Result with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
