//! Servo bus codecs and transports (Dynamixel 2.0, CubeMars AK MIT over CAN/SLCAN) and emulated servos.
//!
//! - [`dynamixel`]: Protocol 2.0 packets, CRC, byte stuffing, stream decoder, X-series table.
//! - [`ak`]: CubeMars AK-series MIT-mode payloads.
//! - [`slcan`]: the Lawicel serial-line CAN protocol.
//! - [`can`]: a transport-independent CAN frame.
//! - [`transport`]: serial port, SocketCAN and SLCAN transports.
//! - [`emu`]: emulated Dynamixel servos and AK motors (behind SLCAN) on pseudo-terminals.
//! - [`bus`]: the [`ServoBus`] trait the arm driver uses, with Dynamixel and AK implementations.

pub mod ak;
pub mod bus;
pub mod can;
pub mod dynamixel;
pub mod emu;
pub mod error;
pub mod slcan;
pub mod transport;

pub use bus::{
    AkBus, AkBusConfig, BusSpec, BusStats, DynamixelBus, DynamixelBusConfig, JointMapping,
    JointReading, RetryPolicy, ServoBus, ServoStats, open_bus,
};
pub use can::CanFrame;
pub use error::{Error, Result};
