//! Transports: a serial port (real or pseudo terminal) and CAN transports
//! (SocketCAN, SLCAN over a serial port) behind one trait.

pub mod can;
pub mod serial;
pub mod slcan;
pub mod socketcan;

pub use can::{CanCounters, CanTransport};
pub use serial::{SerialConfig, SerialLink};
pub use slcan::SlcanTransport;
pub use socketcan::SocketCanTransport;
