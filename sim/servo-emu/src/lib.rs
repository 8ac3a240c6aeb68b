//! Emulated servos for the simulator and for tests: a Dynamixel X-series
//! bus and AK motors behind an SLCAN adapter, each answering on its own
//! pseudo-terminal from a background thread. Simulation only: never on the
//! vehicle. The wire codecs are `uam-servo-bus`'s, the same the arm driver
//! uses.
//!
//! One generic [`ServoEmulator`] holds the servo models, faults and
//! counters; a [`Protocol`] ([`Dynamixel`] or [`AkSlcan`]) parses and
//! answers the requests. [`EmulatedDynamixelBus`] and [`EmulatedAkMotors`]
//! name the two.
//!
//! Time: with [`Clock::Wall`] the thread advances the servo models by the
//! elapsed wall time times a speed factor; with [`Clock::External`] the
//! models move only when the owner calls `step(dt)` (a simulator stepping
//! on its sim clock). `positions()` and friends read the true state under a
//! mutex; `set_fault` injects [`Faults`] per servo.
//!
//! ```
//! use uam_servo_bus::transport::SerialConfig;
//! use uam_servo_bus::{DynamixelBus, DynamixelBusConfig, ServoBus};
//! use uam_servo_emu::{DynamixelEmuConfig, EmulatedDynamixelBus};
//!
//! let emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig::default())?;
//! let mut bus = DynamixelBus::open(&SerialConfig::new(emu.device_path()), DynamixelBusConfig::default())?;
//! bus.start()?; // ping + torque enable
//! assert_eq!(emu.torque_enabled(), vec![true; 4]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod ak;
pub mod dynamixel;
pub mod emulator;
pub mod error;
pub mod model;
pub mod pty;

pub use ak::{AkEmuConfig, AkSlcan, EmulatedAkMotors, MotorState, SlcanAdapter};
pub use dynamixel::{ControlTable, DxlBus, Dynamixel, DynamixelEmuConfig, EmulatedDynamixelBus};
pub use emulator::{EmuState, Protocol, ServoEmulator, ServoSet};
pub use error::{Error, Result};
pub use model::{Block, EmuCounters, Faults, ServoModel};
pub use pty::{Clock, Pty};
