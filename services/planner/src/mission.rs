//! The mission phase machine: steady → approach → grasp → disengage → hold.

use uam_msgs::{InvalidReasons, Phase, UamState};

use crate::params::PhaseParams;

/// What level 1 tracks in this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    /// Current phase.
    pub phase: Phase,
    /// Target pose `x_t = [x, y, z, roll, pitch, yaw]`.
    pub x_t: [f64; 6],
    /// Target rate `ẋ_t` (Eq. 8).
    pub xdot_t: [f64; 6],
    /// Level-1 rows tracked.
    pub rows: [bool; 6],
    /// Gripper commanded closed.
    pub gripper_close: bool,
    /// EE position error to `x_t`, m.
    pub ee_error_m: f64,
}

/// The mission's memory as saved across planner restarts (see
/// [`Mission::snapshot`]); times are state stamps, ns.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MissionState {
    /// Phase name (`approach`).
    pub phase: String,
    /// Stamp of the first valid state.
    pub start_ns: u64,
    /// Stamp the phase was entered at.
    pub phase_ns: u64,
    /// EE position setpoint of the steady phase, m.
    pub setpoint: [f64; 3],
    /// Yaw held, rad.
    pub yaw: f64,
    /// Since when the EE has been within the grasp tolerance (the dwell).
    pub within_since: Option<u64>,
    /// Since when the arm driver has reported the gripper closed.
    pub closed_since: Option<u64>,
    /// Where the rise of the disengage phase starts, m.
    pub rise_from: [f64; 3],
    /// The grasp pose at the last state with a tracked target, m.
    pub grasp_at: Option<[f64; 3]>,
    /// The grasp timed out without the measured hold: holding in place
    /// with the gripper closed.
    #[serde(default)]
    pub grasp_unconfirmed: bool,
}

/// The phase machine. Times are state stamps (sample time), ns.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    p: PhaseParams,
    phase: Phase,
    start_ns: u64,
    phase_ns: u64,
    setpoint: [f64; 3],
    yaw: f64,
    moving_since: Option<u64>,
    within_since: Option<u64>,
    closed_since: Option<u64>,
    rise_from: [f64; 3],
    /// The grasp pose at the last state with a tracked target.
    grasp_at: Option<[f64; 3]>,
    /// Since when the joint state has reported the gripper holding.
    holding_since: Option<u64>,
    /// The grasp timed out without the measured hold.
    grasp_unconfirmed: bool,
    /// A joint state reported a gripper servo: from then on the grasp waits
    /// for its measured hold, whatever a later state says.
    gripper_servo: bool,
}

/// Time the gripper is given beyond its closing time once the arm driver
/// reports it applied, before the UAM rises, s: the simulator (or the real
/// gripper) judges the grasp when the closing ends, and the object must not
/// be pulled away before.
pub const GRIP_SETTLE_S: f64 = 0.1;

/// Longest wait in the grasp phase for the arm driver to report the gripper
/// applied, beyond the closing time, s; then the UAM rises anyway.
pub const GRIP_REPORT_TIMEOUT_S: f64 = 1.0;

fn secs(from: u64, to: u64) -> f64 {
    to.saturating_sub(from) as f64 * 1e-9
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

impl Mission {
    /// A mission waiting for its first valid state.
    pub fn new(p: PhaseParams) -> Self {
        Mission {
            p,
            phase: Phase::Init,
            start_ns: 0,
            phase_ns: 0,
            setpoint: [0.0; 3],
            yaw: 0.0,
            moving_since: None,
            within_since: None,
            closed_since: None,
            rise_from: [0.0; 3],
            grasp_at: None,
            holding_since: None,
            grasp_unconfirmed: false,
            gripper_servo: false,
        }
    }

    /// What the mission has to remember across a restart of the planner.
    pub fn snapshot(&self) -> MissionState {
        MissionState {
            phase: self.phase.name().to_string(),
            start_ns: self.start_ns,
            phase_ns: self.phase_ns,
            setpoint: self.setpoint,
            yaw: self.yaw,
            within_since: self.within_since,
            closed_since: self.closed_since,
            rise_from: self.rise_from,
            grasp_at: self.grasp_at,
            grasp_unconfirmed: self.grasp_unconfirmed,
        }
    }

    /// The mission where `m` left it; `None` when its phase is unknown.
    pub fn restore(p: PhaseParams, m: &MissionState) -> Option<Self> {
        let phase = Phase::ALL.into_iter().find(|ph| ph.name() == m.phase)?;
        Some(Mission {
            p,
            phase,
            start_ns: m.start_ns,
            phase_ns: m.phase_ns,
            setpoint: m.setpoint,
            yaw: m.yaw,
            moving_since: None,
            within_since: m.within_since,
            closed_since: m.closed_since,
            rise_from: m.rise_from,
            grasp_at: m.grasp_at,
            holding_since: None,
            grasp_unconfirmed: m.grasp_unconfirmed,
            gripper_servo: false,
        })
    }

    /// A mission in the hold phase at the state's EE pose, gripper closed:
    /// where a planner goes that finds the gripper closed but cannot trust
    /// what it saved (nothing moves the object, nothing opens the gripper).
    pub fn hold_here(p: PhaseParams, s: &UamState) -> Self {
        let t = s.header.stamp_ns;
        let ee = s.ee_position_w_m;
        let h = p.disengage_height_m;
        Mission {
            phase: Phase::Hold,
            start_ns: t,
            phase_ns: t,
            setpoint: ee,
            yaw: s.ee_rpy_rad[2],
            moving_since: None,
            within_since: None,
            closed_since: Some(t),
            // The hold goal is the top of the rise: start the rise one
            // disengage height below the EE so that the goal is the EE.
            rise_from: [ee[0], ee[1], ee[2] - h],
            grasp_at: None,
            holding_since: None,
            grasp_unconfirmed: false,
            gripper_servo: false,
            p,
        }
    }

    /// True after a grasp that timed out without the measured hold: the
    /// mission holds where it was with the gripper closed.
    pub fn grasp_unconfirmed(&self) -> bool {
        self.grasp_unconfirmed
    }

    /// True from the grasp on: the gripper is commanded closed.
    pub fn gripper_latched(&self) -> bool {
        matches!(self.phase, Phase::Grasp | Phase::Disengage | Phase::Hold)
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The EE position setpoint captured at the first valid state.
    pub fn setpoint(&self) -> [f64; 3] {
        self.setpoint
    }

    /// A cycle without a usable state: running dwell and motion timers restart.
    pub fn interrupt(&mut self) {
        self.moving_since = None;
        self.within_since = None;
    }

    fn enter(&mut self, phase: Phase, t: u64) {
        self.phase = phase;
        self.phase_ns = t;
    }

    fn grasp_pose(&self, s: &UamState) -> [f64; 3] {
        let o = self.p.grasp_offset_m;
        let t = s.target_position_w_m;
        [t[0] + o[0], t[1] + o[1], t[2] + o[2]]
    }

    /// True when the state's target is tracked by mocap. A valid state with
    /// a stale target only comes after the grasp (the object is in the
    /// gripper and its pose follows the EE): it must not be chased.
    fn target_tracked(s: &UamState) -> bool {
        !s.reasons().contains(InvalidReasons::TARGET_STALE)
    }

    /// The grasp goal: the target's grasp pose and velocity while it is
    /// tracked, else the last tracked grasp pose, held still.
    fn grasp_goal(&self, s: &UamState) -> ([f64; 3], [f64; 3]) {
        match self.grasp_at {
            Some(g) if !Self::target_tracked(s) => (g, [0.0; 3]),
            _ => (self.grasp_pose(s), s.target_velocity_w_mps),
        }
    }

    /// Advances the phases with a valid state and returns the goal.
    pub fn update(&mut self, s: &UamState) -> Goal {
        let t = s.header.stamp_ns;
        let ee = s.ee_position_w_m;
        if self.phase == Phase::Init {
            self.start_ns = t;
            self.setpoint = ee;
            self.yaw = s.ee_rpy_rad[2];
            self.enter(Phase::Steady, t);
        }
        if self.phase == Phase::Steady {
            let speed = norm(s.target_velocity_w_mps);
            self.moving_since = if speed > self.p.approach_speed_mps {
                self.moving_since.or(Some(t))
            } else {
                None
            };
            let moving = self
                .moving_since
                .is_some_and(|m| secs(m, t) >= self.p.approach_debounce_s);
            let timed =
                self.p.approach_at_s > 0.0 && secs(self.start_ns, t) >= self.p.approach_at_s;
            if moving || timed {
                self.enter(Phase::Approach, t);
            }
        }
        if matches!(self.phase, Phase::Approach | Phase::Grasp) && Self::target_tracked(s) {
            self.grasp_at = Some(self.grasp_pose(s));
        }
        if matches!(self.phase, Phase::Approach) {
            let g = self.grasp_goal(s).0;
            let err = norm([g[0] - ee[0], g[1] - ee[1], g[2] - ee[2]]);
            self.within_since = if err < self.p.grasp_tolerance_m {
                self.within_since.or(Some(t))
            } else {
                None
            };
            if self
                .within_since
                .is_some_and(|w| secs(w, t) >= self.p.grasp_dwell_s)
            {
                self.enter(Phase::Grasp, t);
            }
        }
        self.gripper_servo |= s.gripper_configured != 0;
        if self.phase == Phase::Grasp && s.gripper_closed != 0 {
            self.closed_since = self.closed_since.or(Some(t));
        }
        if self.phase == Phase::Grasp && self.gripper_servo {
            // A gripper servo measures the grasp: the UAM keeps tracking the
            // target until the joint state reports the hold (settled for
            // GRIP_SETTLE_S), then rises from where the EE is. Without the
            // hold within the timeout it holds where it is, gripper closed.
            self.holding_since = if s.gripper_holding != 0 {
                self.holding_since.or(Some(t))
            } else {
                None
            };
            let held = self
                .holding_since
                .is_some_and(|h| secs(h, t) >= GRIP_SETTLE_S);
            if held {
                self.rise_from = ee;
                self.enter(Phase::Disengage, t);
            } else if self.holding_since.is_none()
                && secs(self.phase_ns, t) >= self.p.grasp_confirm_timeout_s
            {
                tracing::warn!(
                    "grasp not confirmed {:.2} s after the close command: holding here with the gripper closed",
                    self.p.grasp_confirm_timeout_s
                );
                self.grasp_unconfirmed = true;
                let h = self.p.disengage_height_m;
                // The hold goal is the top of the rise: the EE itself.
                self.rise_from = [ee[0], ee[1], ee[2] - h];
                self.enter(Phase::Hold, t);
            }
        } else if self.phase == Phase::Grasp {
            // No gripper servo measures the grasp (an AK bus): the gripper
            // closes from when the arm driver applied the command (reported
            // in the joint state); the UAM keeps tracking the target until
            // the closing is over, then rises from where the EE is.
            let close = self.p.gripper_close_s;
            let closed = self
                .closed_since
                .is_some_and(|c| secs(c, t) >= close + GRIP_SETTLE_S);
            if closed || secs(self.phase_ns, t) >= close + GRIP_REPORT_TIMEOUT_S {
                self.rise_from = ee;
                self.enter(Phase::Disengage, t);
            }
        }
        if self.phase == Phase::Disengage && secs(self.phase_ns, t) >= self.p.disengage_s {
            self.enter(Phase::Hold, t);
        }
        self.goal(s)
    }

    fn goal(&self, s: &UamState) -> Goal {
        let t = s.header.stamp_ns;
        let p = &self.p;
        let (pos, vel, pitch, rows) = match self.phase {
            Phase::Init | Phase::Steady => (self.setpoint, [0.0; 3], 0.0, p.steady_rows),
            Phase::Approach | Phase::Grasp => {
                let (pos, vel) = self.grasp_goal(s);
                (pos, vel, p.grasp_pitch_rad, p.approach_rows)
            }
            Phase::Disengage | Phase::Hold => {
                let rising = self.phase == Phase::Disengage && p.disengage_s > 0.0;
                let frac = if rising {
                    (secs(self.phase_ns, t) / p.disengage_s).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let r = self.rise_from;
                let vz = if rising {
                    p.disengage_height_m / p.disengage_s
                } else {
                    0.0
                };
                (
                    [r[0], r[1], r[2] + p.disengage_height_m * frac],
                    [0.0, 0.0, vz],
                    p.grasp_pitch_rad,
                    p.approach_rows,
                )
            }
        };
        let ee = s.ee_position_w_m;
        Goal {
            phase: self.phase,
            x_t: [pos[0], pos[1], pos[2], 0.0, pitch, self.yaw],
            xdot_t: [vel[0], vel[1], vel[2], 0.0, 0.0, 0.0],
            rows,
            gripper_close: self.gripper_latched(),
            ee_error_m: norm([pos[0] - ee[0], pos[1] - ee[1], pos[2] - ee[2]]),
        }
    }
}
