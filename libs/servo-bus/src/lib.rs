//! Servo bus codecs and transports (Dynamixel 2.0, CubeMars AK MIT over CAN/SLCAN) and emulated servos.
//!
//! - [`dynamixel`]: Protocol 2.0 packets, CRC, byte stuffing, stream decoder, X-series table.
//! - [`ak`]: CubeMars AK-series MIT-mode payloads.
//! - [`slcan`]: the Lawicel serial-line CAN protocol.
//! - [`can`]: a transport-independent CAN frame.

pub mod ak;
pub mod can;
pub mod dynamixel;
pub mod error;
pub mod slcan;

pub use can::CanFrame;
pub use error::{Error, Result};
