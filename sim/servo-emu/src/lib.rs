//! Emulated servos for the simulator and for tests: a Dynamixel X-series
//! bus and AK motors behind an SLCAN adapter, each answering on its own
//! pseudo-terminal from a background thread.
//!
//! Time: with [`Clock::Wall`] the thread advances the servo models by the
//! elapsed wall time times a speed factor; with [`Clock::External`] the
//! models move only when the owner calls `step(dt)` (a simulator stepping
//! on its sim clock). `positions()` and friends read the true state under a
//! mutex; `set_fault` injects [`Faults`] per servo.

pub mod ak;
pub mod dynamixel;
pub mod model;
pub mod pty;

pub use ak::{AkEmuConfig, EmulatedAkMotors};
pub use dynamixel::{DynamixelEmuConfig, EmulatedDynamixelBus};
pub use model::{EmuCounters, Faults, ServoModel};
pub use pty::{Clock, Pty};
