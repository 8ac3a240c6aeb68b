//! Servo bus codecs and transports (Dynamixel 2.0, CubeMars AK MIT over CAN/SLCAN).
//!
//! - [`dynamixel`]: Protocol 2.0 packets, CRC, byte stuffing, stream decoder, X-series table.
//! - [`ak`]: CubeMars AK-series MIT-mode payloads.
//! - [`slcan`]: the Lawicel serial-line CAN protocol.
//! - [`can`]: a transport-independent CAN frame.
//! - [`transport`]: serial port, SocketCAN and SLCAN transports.
//! - [`bus`]: the [`ServoBus`] trait the arm driver uses, with Dynamixel and AK implementations.
//!
//! All bus values are in joint coordinates: each joint's [`JointMapping`]
//! turns them into servo angles (`servo = offset + direction·scale·joint`).
//! Decoders never panic on any input; bad frames are counted in
//! [`BusStats`] and retried within the cycle.
//!
//! The crate knows no configuration file: `uam-config` maps an airframe's
//! bus settings to these types. The emulated servos that SITL and the tests
//! drive these buses against live in the simulation crate `uam-servo-emu`
//! (`sim/servo-emu`).
//!
//! ```
//! use uam_servo_bus::transport::SerialConfig;
//! use uam_servo_bus::{DynamixelBus, DynamixelBusConfig, ServoBus};
//!
//! # use uam_servo_emu::{DynamixelEmuConfig, EmulatedDynamixelBus};
//! let emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig::default())?;
//! let mut bus = DynamixelBus::open(&SerialConfig::new(emu.device_path()), DynamixelBusConfig::default())?;
//! bus.start()?; // ping + torque enable
//! let q0: Vec<f64> = bus.read_states()?.iter().map(|r| r.position_rad).collect();
//! bus.write_goals(&q0)?;
//! assert_eq!(bus.stats().crc_errors, 0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod ak;
pub mod bus;
pub mod can;
pub mod dynamixel;
pub mod error;
pub mod slcan;
pub mod transport;

pub use bus::{
    AkBus, AkBusConfig, BusSpec, BusStats, BusTiming, DynamixelBus, DynamixelBusConfig,
    GripperConfig, GripperReading, JointMapping, JointReading, RetryPolicy, ServoBus, ServoCheck,
    ServoStats, open_bus,
};
pub use can::CanFrame;
pub use error::{Error, Result};
