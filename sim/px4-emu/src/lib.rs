//! An emulated PX4-like autopilot for SITL and tests: simulation only,
//! never on the vehicle. It speaks the same MAVLink as the real one through
//! `uam-mavlink-link`'s codecs (modes, setpoints, ACKs, heartbeats) and the
//! one ENU/NED conversion of `uam-kinematics`.
//!
//! - [`emulator`]: the autopilot as a pure state machine ([`Px4Emulator`]):
//!   messages and time in, messages and a velocity command for the plant out;
//!   and the telemetry it streams (LOCAL_POSITION_NED, ATTITUDE,
//!   ATTITUDE_QUATERNION, ODOMETRY) encoded from the plant's ENU/FLU state.
//! - [`autopilot`]: the same served on a UDP port from a thread
//!   ([`EmulatedAutopilot`]), the owner writing the plant state and reading
//!   the command through an [`AutopilotHandle`].
//! - [`clock`]: its time source (wall or sim clock).
//! - [`vision`]: the position estimate from external vision (PX4 without
//!   GPS, the default: [`EvConfig`]).

pub mod autopilot;
pub mod clock;
pub mod control;
pub mod emulator;
pub mod error;
pub mod failsafe;
pub mod params;
pub mod setpoint;
pub mod status;
pub mod vision;

pub use autopilot::{AutopilotHandle, AutopilotStatus, EmulatedAutopilot};
pub use clock::{Clock, ManualClock, WallClock};
pub use emulator::{
    AutopilotCommand, EmulatorConfig, EmulatorStats, PilotAction, PlantState, Px4Emulator,
};
pub use error::{Error, Result};
pub use failsafe::OffboardLossAction;
pub use setpoint::{SetpointRejection, TrajectorySetpoint};
pub use status::GeoOrigin;
pub use vision::EvConfig;
