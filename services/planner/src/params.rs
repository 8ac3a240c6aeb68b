//! The planner's settings, from an airframe and a scenario's mission.

use uam_config::{Airframe, FromAirframe, Mission, PlannerMode, SolverBackend, mission::Phases};
use uam_kinematics::UamModel;

use crate::PlannerError;

/// Everything the mission phases need, from the scenario's `[mission.phases]`.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseParams {
    /// Level-1 rows of the steady phase, over `x y z roll pitch yaw`.
    pub steady_rows: [bool; 6],
    /// Level-1 rows from the approach on.
    pub approach_rows: [bool; 6],
    /// The approach starts when the target's speed exceeds this, m/s ...
    pub approach_speed_mps: f64,
    /// ... for this long without a break, s (a single noisy sample does not count).
    pub approach_debounce_s: f64,
    /// ... or at this time after the first valid state, s (0: only on motion).
    pub approach_at_s: f64,
    /// EE grasp position relative to the target (ENU), m.
    pub grasp_offset_m: [f64; 3],
    /// EE pitch at the grasp, rad.
    pub grasp_pitch_rad: f64,
    /// Grasp tolerance on the EE position error, m.
    pub grasp_tolerance_m: f64,
    /// Time the error must stay within the tolerance, s.
    pub grasp_dwell_s: f64,
    /// Time the gripper takes to close, s.
    pub gripper_close_s: f64,
    /// Rise after the grasp, m.
    pub disengage_height_m: f64,
    /// Duration of the rise, s.
    pub disengage_s: f64,
    /// With a gripper servo that measures the hold: the longest wait in the
    /// grasp phase for the hold, from the close command on, s; then the UAM
    /// holds where it is with the gripper closed (`planner.grasp_confirm_timeout_s`).
    pub grasp_confirm_timeout_s: f64,
}

/// Default of `planner.grasp_confirm_timeout_s`, s.
pub const GRASP_CONFIRM_TIMEOUT_S: f64 = 1.0;

impl PhaseParams {
    /// From a mission's phases.
    pub fn from_mission(p: &Phases) -> Self {
        PhaseParams {
            steady_rows: Phases::row_mask(&p.steady_rows),
            approach_rows: Phases::row_mask(&p.approach_rows),
            approach_speed_mps: p.approach_speed_mps,
            approach_debounce_s: 0.1,
            approach_at_s: p.approach_at_s,
            grasp_offset_m: p.grasp_offset_m,
            grasp_pitch_rad: p.grasp_pitch_rad,
            grasp_tolerance_m: p.grasp_tolerance_m,
            grasp_dwell_s: p.grasp_dwell_s,
            gripper_close_s: p.gripper_close_s,
            disengage_height_m: p.disengage_height_m,
            disengage_s: p.disengage_s,
            grasp_confirm_timeout_s: GRASP_CONFIRM_TIMEOUT_S,
        }
    }
}

/// Settings of the [`crate::Planner`].
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerParams {
    /// Kinematic and mass model.
    pub model: UamModel,
    /// Joint limits, rad.
    pub q_min: Vec<f64>,
    /// Joint limits, rad.
    pub q_max: Vec<f64>,
    /// Lower bounds of ξ_c = [Ṗ_b, ψ̇_b, q̇].
    pub xi_lower: Vec<f64>,
    /// Upper bounds of ξ_c.
    pub xi_upper: Vec<f64>,
    /// Level-1 gain on (x, y, z, roll, pitch, yaw).
    pub k1: [f64; 6],
    /// Level-2 gain.
    pub k2: f64,
    /// Level-3 gain.
    pub k3: f64,
    /// σ_G below which the CoG row's desired rate is damped, m² (the knee).
    pub cog_knee_m2: f64,
    /// Floor of σ_G in the scaling of the CoG row to the offset, m² (keeps
    /// the scaling finite at σ_G = 0).
    pub cog_norm_m2: f64,
    /// Damping of the CoG level's joint motion, m/rad: where the CoG offset
    /// cannot change within the higher levels' freedom, the joints follow
    /// the preferred posture instead of running to a bound.
    pub cog_damping: f64,
    /// Preferred posture, rad (the scenario's initial joint state): decides
    /// the way out of the stretched arm's stationary point of σ_G.
    pub preferred_q: Vec<f64>,
    /// Rate at which the joints drift toward the preferred posture where
    /// nothing else asks for motion, 1/s.
    pub posture_gain: f64,
    /// The regularising last level `min ‖ξ‖²` (off when the airframe's weight is 0).
    pub regularize: bool,
    /// Mode.
    pub mode: PlannerMode,
    /// Backend of the strict-priority modes.
    pub backend: SolverBackend,
    /// Level weights of the weighted baseline.
    pub weights: [f64; 3],
    /// Hard-limit mode: fraction of the remaining range per period.
    pub hard_limit_gain: f64,
    /// Control period of the hard-limit bounds, s.
    pub period_s: f64,
    /// A state older than this is stale, ns.
    pub state_timeout_ns: u64,
    /// An autopilot state older than this is stale, ns: the gate then
    /// holds as if the autopilot were not engaged.
    pub autopilot_timeout_ns: u64,
    /// Gripper command repetition period, ns.
    pub gripper_period_ns: u64,
    /// Mission phases.
    pub phases: PhaseParams,
}

impl PlannerParams {
    /// From an airframe and a mission (phases and the preferred posture).
    pub fn new(a: &Airframe, m: &Mission) -> Result<Self, PlannerError> {
        let model = UamModel::from_airframe(a);
        model.validate()?;
        let n = model.n_joints();
        if n > uam_msgs::MAX_JOINTS {
            return Err(PlannerError::Config(format!(
                "{n} joints, messages carry at most {}",
                uam_msgs::MAX_JOINTS
            )));
        }
        if m.preferred_q_rad.len() != n {
            return Err(PlannerError::Config(format!(
                "scenario mission.preferred_q_rad has {} entries, the arm {n} joints",
                m.preferred_q_rad.len()
            )));
        }
        let (xi_lower, xi_upper) = a.xi_bounds();
        let p = &a.planner;
        let confirm = p.grasp_confirm_timeout_s;
        if !(confirm.is_finite() && confirm > 0.0 && confirm <= 30.0) {
            return Err(PlannerError::Config(format!(
                "planner.grasp_confirm_timeout_s must be in (0, 30] s, got {confirm}"
            )));
        }
        let mut phases = PhaseParams::from_mission(&m.phases);
        phases.grasp_confirm_timeout_s = confirm;
        Ok(PlannerParams {
            q_min: a.arm.joints.iter().map(|j| j.limit_rad[0]).collect(),
            q_max: a.arm.joints.iter().map(|j| j.limit_rad[1]).collect(),
            model,
            xi_lower,
            xi_upper,
            k1: p.k1,
            k2: p.k2,
            k3: p.k3,
            cog_knee_m2: p.cog_damping_m2.max(0.0),
            cog_norm_m2: 1e-8,
            cog_damping: 0.02,
            preferred_q: m.preferred_q_rad.clone(),
            posture_gain: 0.05,
            regularize: p.regularization > 0.0,
            mode: p.mode,
            backend: p.backend,
            weights: p.weights,
            hard_limit_gain: p.hard_limit_gain,
            period_s: p.period_s,
            state_timeout_ns: (a.timeouts.state_ms.max(0.0) * 1e6) as u64,
            autopilot_timeout_ns: (a.timeouts.autopilot_ms.max(0.0) * 1e6) as u64,
            gripper_period_ns: (1e9 / a.rates.gripper_hz.max(1e-3)) as u64,
            phases,
        })
    }

    /// Number of variables of ξ_c.
    pub fn n_vars(&self) -> usize {
        self.xi_lower.len()
    }
}
