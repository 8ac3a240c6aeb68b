//! An emulated PX4-like autopilot for SITL and tests: simulation only,
//! never on the vehicle. It speaks the same MAVLink as the real one through
//! `uam-mavlink-link`'s codecs (modes, setpoints, ACKs, heartbeats) and the
//! one ENU/NED conversion of `uam-kinematics`. Any MAVLink client can fly
//! it as it flies PX4 SITL: the stack's own bridge, a MAVSDK script, a
//! ground station.
//!
//! - [`emulator`]: the autopilot as a pure state machine ([`Px4Emulator`]):
//!   messages and time in, messages and a velocity command for the plant out;
//!   and the telemetry it streams (LOCAL_POSITION_NED, ATTITUDE,
//!   ATTITUDE_QUATERNION, ODOMETRY) encoded from the plant's ENU/FLU state.
//! - [`setpoint`]: SET_POSITION_TARGET_LOCAL_NED as PX4 takes it.
//! - [`control`]: the position, velocity and yaw loops that turn a setpoint
//!   into the plant's velocity command.
//! - [`failsafe`]: the offboard-loss action (`COM_OBL_RC_ACT`) and PX4's
//!   fall-through of failsafe modes.
//! - [`status`]: SYS_STATUS, EXTENDED_SYS_STATE, GLOBAL_POSITION_INT,
//!   HOME_POSITION, AUTOPILOT_VERSION, TIMESYNC.
//! - [`params`]: the parameters it uses, over the parameter protocol.
//! - [`autopilot`]: the same served on a UDP port from a thread
//!   ([`EmulatedAutopilot`]), the owner writing the plant state and reading
//!   the command through an [`AutopilotHandle`].
//! - [`clock`]: its time source (wall or sim clock).
//! - [`vision`]: the position estimate from external vision (PX4 without
//!   GPS, the default: [`EvConfig`]).
//!
//! # What of PX4 is emulated, and after which PX4 source
//!
//! Paths are in the PX4-Autopilot repository; names of parameters are
//! PX4's, with PX4's defaults.
//!
//! | behaviour | PX4 source |
//! |---|---|
//! | HEARTBEAT with `custom_mode` (main mode bits 16–23, sub mode 24–31), CURRENT_MODE | `src/modules/mavlink/streams/HEARTBEAT.hpp`, `CURRENT_MODE.hpp`, `src/modules/commander/px4_custom_mode.h` |
//! | SET_POSITION_TARGET_LOCAL_NED: every `type_mask` (position, velocity, acceleration, yaw, yaw rate, per field), `MAV_FRAME_LOCAL_NED`, `MAV_FRAME_BODY_NED` (velocity and acceleration turned by the heading, position ignored); `MAV_FRAME_LOCAL_OFFSET_NED`, `MAV_FRAME_BODY_OFFSET_NED` and other frames refused as unsupported; a force setpoint or an empty one refused | `src/modules/mavlink/mavlink_receiver.cpp` (`handle_message_set_position_target_local_ned`), user guide `docs/en/flight_modes/offboard.md` ("MAVLink Offboard Control") |
//! | OFFBOARD (and arming in it) accepted while a setpoint came less than `COM_OF_LOSS_T` (1 s) ago: no rate is asked for | `src/modules/commander/HealthAndArmingChecks/checks/offboardCheck.cpp` |
//! | offboard loss after `COM_OF_LOSS_T`: `COM_OBL_RC_ACT` (0 Position, 1 Altitude, 2 Stabilized, 3 Return, 4 Land, 5 Hold, 6 Terminate, 7 Disarm; default 0), falling through Position → Altitude → Stabilized → Hold → Return → Land → Descend → Terminate where a mode cannot run (Position, Altitude and Stabilized need a manual control signal, the position modes a position): without an RC the default ends in Hold | `src/modules/commander/commander_params.c`, `failsafe/failsafe.cpp` (`fromOffboardLossActParam`, `checkModeFallback`), `failsafe/framework.cpp` |
//! | position loop: `MPC_XY_P` 0.95, `MPC_Z_P` 1, velocity feed-forward, `MPC_XY_VEL_MAX` 12 m/s, `MPC_Z_VEL_MAX_UP` 3 m/s, `MPC_Z_VEL_MAX_DN` 1.5 m/s; yaw `MC_YAW_P` 2.8, `MC_YAWRATE_MAX` 200°/s | `src/modules/mc_pos_control/PositionControl/PositionControl.cpp`, `mc_pos_control_params.c`, `mc_att_control_params.c` |
//! | `MAV_CMD_NAV_TAKEOFF` (altitude AMSL, or `MIS_TAKEOFF_ALT` 2.5 m above home when NaN) at `MPC_TKO_SPEED` 1.5 m/s, then Hold; `MAV_CMD_NAV_LAND` at `MPC_LAND_SPEED` 0.7 m/s, disarm `COM_DISARM_LAND` 2 s after touchdown | `src/modules/navigator/takeoff.cpp`, `land.cpp`, `src/modules/commander/Commander.cpp` |
//! | `MAV_CMD_DO_SET_MODE` and SET_MODE; arm and disarm with the mode's requirements (no arming in a position mode without a position estimate, none in OFFBOARD without the offboard signal); COMMAND_ACK to the sender | `mavlink_receiver.cpp` (`handle_message_set_mode`, `acknowledge`), `Commander.cpp`, `HealthAndArmingChecks/checks/modeCheck.cpp`, `ModeUtil/mode_requirements.cpp` |
//! | position estimate from external vision (ODOMETRY), lost after `EKF2_NOAID_TOUT` (5 s); the fallbacks of a lost estimate | `src/modules/ekf2/EKF/aid_sources/external_vision/ev_control.cpp`, `failsafe/failsafe.cpp` ([`vision`]) |
//! | `MAV_CMD_SET_MESSAGE_INTERVAL` (HEARTBEAT fixed, unknown ids FAILED), `MAV_CMD_REQUEST_MESSAGE`, `MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES`, `MAV_CMD_GET_HOME_POSITION` | `mavlink_receiver.cpp` (`set_message_interval`, `handle_request_message_command`, `evaluate_target_ok`) |
//! | SYS_STATUS (sensor and pre-arm health), EXTENDED_SYS_STATE (landed state), GLOBAL_POSITION_INT and HOME_POSITION (home at the first position and at arming) from [`GeoOrigin`] (PX4 SITL's default home), AUTOPILOT_VERSION | `src/modules/mavlink/streams/SYS_STATUS.hpp`, `EXTENDED_SYS_STATE.hpp`, `GLOBAL_POSITION_INT.hpp`, `HOME_POSITION.hpp`, `AUTOPILOT_VERSION.hpp`, `mavlink_main.cpp` |
//! | TIMESYNC answered (our time in `tc1`) | `src/modules/mavlink/mavlink_timesync.cpp` |
//! | MAVLink 2 signing with a key ([`autopilot`]): every frame sent signed; unsigned or wrongly signed frames dropped except HEARTBEAT and RADIO_STATUS (PX4's allowlist; ADSB_VEHICLE and COLLISION only on a traffic link, which the emulator has not); SETUP_SIGNING applied when broadcast or addressed to us and disarmed, a blank key clearing signing (signed, once a key is active) | `src/modules/mavlink/mavlink_sign_control.cpp` (`accept_unsigned`, `check_for_signing`), user guide `docs/en/mavlink/message_signing.md` |
//! | parameter protocol (list, read by name or index, set with the new value echoed; integers bytewise) for the parameters above | `src/modules/mavlink/mavlink_parameters.cpp` |
//!
//! Not emulated: attitude, rate, thrust and actuator setpoints; SET_POSITION_TARGET_GLOBAL_INT;
//! missions; Return mode's flight (AUTO.RTL holds); RC input; the land
//! detector (touchdown is home's height); the EKF's filtering and delays.
//! Stricter than PX4: a setpoint with a non-finite used field is dropped.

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

pub use autopilot::{
    AutopilotHandle, AutopilotStatus, EmulatedAutopilot, PX4_UNSIGNED_ALLOWLIST, px4_signing,
};
pub use clock::{Clock, ManualClock, WallClock};
pub use emulator::{
    AutopilotCommand, EmulatorConfig, EmulatorStats, PilotAction, PlantState, Px4Emulator,
    SigningChange,
};
pub use error::{Error, Result};
pub use failsafe::OffboardLossAction;
pub use setpoint::{SetpointRejection, TrajectorySetpoint};
pub use status::GeoOrigin;
pub use vision::EvConfig;
