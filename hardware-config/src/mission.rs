//! The mission schema: what the flight planner reads of a scenario file
//! (its `[mission]` table): the phases, their timing and rows, the grasp
//! pose, tolerance and dwell, and the preferred arm posture. Nothing here
//! describes the simulated world (see [`crate::scenario::Sim`]).

use serde::{Deserialize, Serialize};

/// The mission the planner flies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mission {
    /// Preferred arm posture, rad (one per joint of the airframe): decides
    /// which way the planner leaves a stationary point of the CoG task (the
    /// stretched arm, q = 0) instead of the sign of numerical noise.
    pub preferred_q_rad: Vec<f64>,
    /// Mission phases.
    pub phases: Phases,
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
