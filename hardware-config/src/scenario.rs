//! The scenario schema: a SITL experiment is the mission the planner flies
//! (`[mission]`, see [`crate::mission`]) and the world the simulator plays
//! (`[sim]`): the run's duration, the initial state, the target's moving
//! platform, the plant, the pilot and the simulated motion capture. Only
//! the simulator reads `[sim]`; the planner loads `[mission]` alone.

use serde::{Deserialize, Serialize};

use crate::mission::Mission;

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A name for logs and reports.
    pub name: String,
    /// The mission the planner flies.
    pub mission: Mission,
    /// The world the simulator plays.
    pub sim: Sim,
}

/// What only the simulator reads: the run, the initial state, the target,
/// the plant, the pilot and the simulated motion capture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sim {
    /// Sim time at which the run ends, s.
    pub duration_s: f64,
    /// Initial state of the vehicle.
    pub initial: Initial,
    /// The target and its moving platform.
    pub target: Target,
    /// Simulated motion capture.
    #[serde(default)]
    pub mocap: MocapSim,
    /// Simulated vehicle.
    #[serde(default)]
    pub plant: Plant,
    /// The pilot: when the RC arm and mode switches move.
    #[serde(default)]
    pub pilot: Pilot,
}

/// The pilot of a SITL run. The simulator acts on its emulated autopilot as
/// an RC switch would: the companion never arms or takes OFFBOARD itself.
/// A time past `duration_s` means "never".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Pilot {
    /// Sim time at which the pilot arms, s (0.5).
    pub arm_at_s: f64,
    /// Sim time at which the pilot switches to OFFBOARD, s (1.0). PX4 refuses
    /// the switch without a setpoint stream; the pilot then tries again every
    /// `retry_s`.
    pub offboard_at_s: f64,
    /// Time between two tries of a refused switch, s (0.5).
    pub retry_s: f64,
    /// Sim time at which the pilot takes over (switches to POSCTL), s; none by default.
    pub takeover_at_s: Option<f64>,
}

impl Default for Pilot {
    fn default() -> Self {
        Pilot {
            arm_at_s: 0.5,
            offboard_at_s: 1.0,
            retry_s: 0.5,
            takeover_at_s: None,
        }
    }
}

/// Initial state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    /// Body position (ENU), m.
    pub body_position_w_m: [f64; 3],
    /// Body yaw, rad.
    #[serde(default)]
    pub body_yaw_rad: f64,
    /// Joint angles, rad (one per joint of the airframe).
    pub q_rad: Vec<f64>,
}

/// The target on its moving platform: at rest until `start_s`, then moving
/// at `velocity_w_mps` (and along `waypoints` when given).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    /// Initial position of the object (ENU), m.
    pub position_w_m: [f64; 3],
    /// Yaw of the object, rad.
    #[serde(default)]
    pub yaw_rad: f64,
    /// Sim time at which the platform starts to move, s.
    pub start_s: f64,
    /// Platform velocity (ENU) once moving, m/s.
    pub velocity_w_mps: [f64; 3],
    /// Time the platform ramps up to its velocity, s.
    #[serde(default)]
    pub ramp_s: f64,
    /// Time after which the platform stops again, s from `start_s` (0: never).
    #[serde(default)]
    pub move_duration_s: f64,
}

/// Simulated motion capture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MocapSim {
    /// Position noise (1 σ), m.
    pub noise_m: f64,
    /// Attitude noise (1 σ), rad.
    pub noise_rad: f64,
    /// Latency from capture to publication, ms.
    pub latency_ms: f64,
    /// Probability that a frame is dropped.
    pub dropout_probability: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for MocapSim {
    fn default() -> Self {
        MocapSim {
            noise_m: 0.0005,
            noise_rad: 0.001,
            latency_ms: 0.0,
            dropout_probability: 0.0,
            seed: 1,
        }
    }
}

/// Simulated vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Plant {
    /// Time constant of the velocity loop, s.
    pub velocity_tau_s: f64,
    /// Time constant of the yaw-rate loop, s.
    pub yaw_tau_s: f64,
    /// Time constant of the servos, s.
    pub servo_tau_s: f64,
    /// Largest servo speed, rad/s.
    pub servo_max_radps: f64,
    /// Physics step, s.
    pub step_s: f64,
}

impl Default for Plant {
    fn default() -> Self {
        Plant {
            velocity_tau_s: 0.15,
            yaw_tau_s: 0.1,
            servo_tau_s: 0.03,
            servo_max_radps: 5.0,
            step_s: 0.001,
        }
    }
}
