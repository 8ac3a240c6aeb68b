//! The scenario schema: initial state, target trajectory, phase timing,
//! grasp tolerance and dwell, simulated sensor imperfections.

use serde::{Deserialize, Serialize};

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A name for logs and reports.
    pub name: String,
    /// Sim time at which the run ends, s.
    pub duration_s: f64,
    /// Initial state of the vehicle.
    pub initial: Initial,
    /// The target and its moving platform.
    pub target: Target,
    /// Mission phases.
    pub phases: Phases,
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

/// Mission phases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Phases {
    /// Level-1 rows tracked in the steady phase, of `x y z roll pitch yaw`.
    pub steady_rows: Vec<String>,
    /// Level-1 rows tracked from the approach on.
    pub approach_rows: Vec<String>,
    /// Approach starts when the target's speed exceeds this, m/s.
    pub approach_speed_mps: f64,
    /// Approach starts at this time at the latest, s (0: only on motion).
    #[serde(default)]
    pub approach_at_s: f64,
    /// Grasp pose relative to the target (ENU offset of the EE), m.
    #[serde(default)]
    pub grasp_offset_m: [f64; 3],
    /// Pitch of the EE at the grasp, rad.
    #[serde(default)]
    pub grasp_pitch_rad: f64,
    /// The EE must stay within this distance of the grasp pose, m.
    pub grasp_tolerance_m: f64,
    /// ... for this long before the gripper closes, s.
    pub grasp_dwell_s: f64,
    /// Time the gripper takes to close, s.
    pub gripper_close_s: f64,
    /// Height of the rise after the grasp, m.
    pub disengage_height_m: f64,
    /// Duration of the rise, s.
    pub disengage_s: f64,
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

/// Names of the level-1 rows, in order.
pub const EE_ROWS: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

impl Phases {
    /// The rows of `names` as a mask over [`EE_ROWS`] (unknown names are
    /// rejected at load, so they never reach here).
    pub fn row_mask(names: &[String]) -> [bool; 6] {
        let mut m = [false; 6];
        for n in names {
            if let Some(i) = EE_ROWS.iter().position(|r| r == n) {
                m[i] = true;
            }
        }
        m
    }
}
