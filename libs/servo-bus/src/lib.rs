//! Servo bus codecs and transports (Dynamixel 2.0, CubeMars AK MIT over CAN/SLCAN) and emulated servos.
//!
//! - [`dynamixel`]: Protocol 2.0 packets, CRC, byte stuffing, stream decoder, X-series table.

pub mod dynamixel;
pub mod error;

pub use error::{Error, Result};
