//! The planner step: a state in, references and a status out.

use std::time::Instant;

use hqp::{BackendKind, Options, Regularization, Solution, Solver, Status, WeightedOptions};
use uam_config::{Airframe, PlannerMode, SolverBackend};
use uam_msgs::stamp::{self, Stamp};
use uam_msgs::{
    AutopilotState, Backend, BodyVelocityRef, FlightMode, GripperCmd, JointVelocityRef, MAX_JOINTS,
    MAX_LEVELS, Phase, PlannerStatus, ServiceState, SkipReason, UamState, counters,
};

use crate::PlannerError;
use crate::mission::Mission;
use crate::params::PlannerParams;
use crate::resume::{self, Decision, Snapshot};
use crate::tasks::TaskBuilder;

/// `PlannerStatus::flags`: the EE Euler map was near singular (damped inverse).
pub const FLAG_EE_NEAR_SINGULAR: u64 = 1 << 0;
/// `PlannerStatus::flags`: the answer breaks the velocity box (NSB only; not clamped).
pub const FLAG_BOX_VIOLATED: u64 = 1 << 1;
/// `PlannerStatus::flags`: a level was solved with reduced accuracy.
pub const FLAG_INACCURATE: u64 = 1 << 2;
/// `PlannerStatus::flags`: holding (zero references, mission not started or
/// paused) because the autopilot is not armed in offboard mode.
pub const FLAG_AUTOPILOT_HOLD: u64 = 1 << 3;
/// `PlannerStatus::flags`, with [`FLAG_AUTOPILOT_HOLD`]: the hold is because
/// no autopilot state arrived within `timeouts.autopilot_ms` (none yet, the
/// bridge or the autopilot lost, or only future-stamped ones).
pub const FLAG_AUTOPILOT_STALE: u64 = 1 << 4;
/// `PlannerStatus::flags`: zero references went out because this cycle could
/// not plan (the state invalid or stale, the solver failed or its answer was
/// bad; `skip_reason` says which), stamped at the cycle's time so that the
/// drivers hold at once instead of at their reference timeout.
/// `published` stays 0: no planned reference was published.
pub const FLAG_SAFETY_HOLD: u64 = 1 << 5;
/// `PlannerStatus::flags`: the grasp timed out without the gripper's
/// measured hold (`planner.grasp_confirm_timeout_s`): the mission holds
/// where it is with the gripper closed; health Degraded `grasp not confirmed`.
pub const FLAG_GRASP_NOT_CONFIRMED: u64 = 1 << 6;

/// A strict-priority answer outside the box by more than this is rejected.
const BOX_TOLERANCE: f64 = 1e-6;

/// The solver backend for a mode and a configured backend: the one place
/// that maps configuration to the `hqp` crate's backends.
pub fn backend_kind(mode: PlannerMode, backend: SolverBackend) -> BackendKind {
    match mode {
        PlannerMode::Weighted => BackendKind::Weighted,
        PlannerMode::Nsb => BackendKind::Nsb,
        PlannerMode::Paper | PlannerMode::HardLimits => match backend {
            SolverBackend::Native => BackendKind::Native,
            SolverBackend::Clarabel => BackendKind::Clarabel,
        },
    }
}

/// `PlannerStatus::backend` of a backend.
pub fn backend_number(b: BackendKind) -> Backend {
    match b {
        BackendKind::Clarabel => Backend::Clarabel,
        BackendKind::Native => Backend::Native,
        BackendKind::Weighted => Backend::Weighted,
        BackendKind::Nsb => Backend::Nsb,
    }
}

/// Counts one status into the health counters: a published cycle or its
/// skip reason. A future-stamped state is counted by
/// [`Planner::future_stamps`], not here.
pub fn tally(c: &mut counters::Planner, st: &PlannerStatus) {
    match st.skip() {
        Ok(SkipReason::None) => c.published += 1,
        Ok(SkipReason::StateInvalid) => c.state_invalid += 1,
        Ok(SkipReason::StateStale) => c.state_stale += 1,
        Ok(SkipReason::SolverFailed) => c.solver_failed += 1,
        Ok(SkipReason::StateFuture) => {}
        Ok(SkipReason::NoState) => c.no_state += 1,
        Ok(SkipReason::BadSolution) | Err(_) => c.bad_solution += 1,
    }
}

/// The health state and detail after a cycle with status `st` (`holding`:
/// [`Planner::holding`]); a `&'static str`, so that the loop copies it into
/// the health's buffer without allocating.
pub fn health_of(st: &PlannerStatus, holding: bool) -> (ServiceState, &'static str) {
    match st.skip() {
        // An input is missing: degraded, holding.
        Ok(SkipReason::None) if st.flags & FLAG_AUTOPILOT_STALE != 0 => {
            (ServiceState::Degraded, "holding: autopilot state stale")
        }
        Ok(SkipReason::None) if holding => (ServiceState::Ok, "holding: autopilot not in offboard"),
        Ok(SkipReason::None) if st.flags & FLAG_GRASP_NOT_CONFIRMED != 0 => {
            (ServiceState::Degraded, "grasp not confirmed: holding")
        }
        Ok(SkipReason::None) => (ServiceState::Ok, Phase::from_u64(st.phase).name()),
        Ok(r) => (ServiceState::Degraded, r.name()),
        Err(_) => (ServiceState::Degraded, "unknown skip reason"),
    }
}

/// What one step produces. Actuator messages are `None` when the state
/// could not be planned on; the status always says why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// Body-velocity reference.
    pub body: Option<BodyVelocityRef>,
    /// Joint-rate reference.
    pub joints: Option<JointVelocityRef>,
    /// Gripper command, on change and at the repetition rate.
    pub gripper: Option<GripperCmd>,
    /// Status of the step.
    pub status: PlannerStatus,
}

/// Time spent in each stage of the last [`Planner::step`], ns. A stage the
/// cycle did not reach is 0.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StageTimes {
    /// The state to the model's input: stamp and validity checks, the
    /// autopilot gate, the mission phase machine, the snapshot bookkeeping.
    pub decode_ns: u64,
    /// The kinematic model: FK, the EE Jacobians, `σ_L`/`J_L`, `σ_G`/`J_G`.
    pub model_ns: u64,
    /// Task assembly: the box and the HQP levels.
    pub tasks_ns: u64,
    /// The HQP solve.
    pub solve_ns: u64,
    /// The answer's checks (finite, in the box) and the output messages.
    pub checks_ns: u64,
}

impl StageTimes {
    /// The whole step, ns.
    pub fn total_ns(&self) -> u64 {
        self.decode_ns + self.model_ns + self.tasks_ns + self.solve_ns + self.checks_ns
    }
}

fn ns_since(t: &mut Instant) -> u64 {
    let now = Instant::now();
    let d = now.duration_since(*t).as_nanos() as u64;
    *t = now;
    d
}

/// What is due to be saved: the mission at a state, made into a
/// [`Snapshot`] only when handed out (off the cycle's path).
#[derive(Debug, Clone)]
struct PendingSave {
    mission: Mission,
    saved_at_ns: u64,
    ee_position_w_m: [f64; 3],
    gripper_closed: bool,
}

/// The planner: mission phases, the HQP and the bookkeeping of one control loop.
#[derive(Debug)]
pub struct Planner {
    p: PlannerParams,
    mission: Mission,
    solver: Solver,
    last_input_ns: Option<u64>,
    gripper: Option<(bool, u64)>,
    engaged: Option<bool>,
    /// Stamp of the last autopilot state taken.
    autopilot_ns: Option<u64>,
    future_stamps: u64,
    /// What a restarted planner read back, until its first valid state
    /// decides what to make of it.
    pending_resume: Option<Option<Result<Snapshot, String>>>,
    decision: Option<Decision>,
    /// Phase and stamp of the last snapshot handed out.
    last_saved: Option<(Phase, u64)>,
    to_save: Option<PendingSave>,
    scenario: String,
    builder: TaskBuilder,
    solution: Solution,
    stages: StageTimes,
}

/// True when the autopilot follows offboard setpoints: heartbeat fresh,
/// armed, in offboard mode.
pub fn autopilot_engaged(a: &AutopilotState) -> bool {
    a.heartbeat_ok != 0 && a.armed != 0 && FlightMode::from_u64(a.mode) == FlightMode::Offboard
}

impl Planner {
    /// A planner with these settings.
    pub fn new(p: PlannerParams) -> Self {
        let options = Options {
            regularization: if p.regularize {
                Regularization::MinNorm
            } else {
                Regularization::Off
            },
            ..Options::default()
        };
        let mut solver = Solver::with_options(backend_kind(p.mode, p.backend), options);
        solver.weighted_options = WeightedOptions {
            weights: p.weights.to_vec(),
            ..WeightedOptions::default()
        };
        Planner {
            mission: Mission::new(p.phases.clone()),
            p,
            solver,
            last_input_ns: None,
            gripper: None,
            engaged: None,
            autopilot_ns: None,
            future_stamps: 0,
            pending_resume: None,
            decision: None,
            last_saved: None,
            to_save: None,
            scenario: String::new(),
            builder: TaskBuilder::default(),
            solution: Solution::default(),
            stages: StageTimes::default(),
        }
    }

    /// Starts from what a previous planner saved (`None`: nothing saved;
    /// `Err`: unreadable): the first valid state decides whether to resume
    /// ([`resume::decide`]). Snapshots to save are then handed out by
    /// [`Planner::take_snapshot`], tagged with `scenario`.
    pub fn resume_from(&mut self, saved: Option<Result<Snapshot, String>>, scenario: &str) {
        self.scenario = scenario.to_string();
        self.pending_resume = Some(saved);
    }

    /// How the planner began, once its first valid state decided it.
    pub fn take_decision(&mut self) -> Option<Decision> {
        self.decision.take()
    }

    /// The mission to save, at each phase change and every
    /// [`resume::SAVE_PERIOD_NS`] while it runs (after [`Planner::resume_from`]).
    pub fn take_snapshot(&mut self) -> Option<Snapshot> {
        self.to_save.take().map(|p| Snapshot {
            version: resume::VERSION,
            scenario: self.scenario.clone(),
            saved_at_ns: p.saved_at_ns,
            ee_position_w_m: p.ee_position_w_m,
            gripper_closed: p.gripper_closed,
            mission: p.mission.snapshot(),
        })
    }

    /// Time spent in each stage of the last [`Planner::step`].
    pub fn last_stages(&self) -> StageTimes {
        self.stages
    }

    /// Plans only while the autopilot follows the body references: until
    /// [`Planner::on_autopilot`] reports it armed in offboard mode (and
    /// whenever it leaves that mode) the planner holds: zero body and joint
    /// rates, the mission not started or paused. It also holds while the
    /// last autopilot state is older than `timeouts.autopilot_ms`
    /// ([`FLAG_AUTOPILOT_STALE`]): a lost bridge or autopilot is not engaged.
    /// Without this gate (the default of [`Planner::new`]) it plans on
    /// every valid state.
    pub fn gate_on_autopilot(&mut self) {
        self.engaged.get_or_insert(false);
    }

    /// Takes the autopilot's state (used when gated), received at `now_ns`
    /// in the service clock. One stamped beyond the future margin is
    /// dropped and counted ([`Planner::future_stamps`]).
    pub fn on_autopilot(&mut self, a: &AutopilotState, now_ns: u64) {
        if stamp::check(a.header.stamp_ns, now_ns, u64::MAX).is_future() {
            self.future_stamps += 1;
            return;
        }
        self.autopilot_ns = Some(a.header.stamp_ns);
        if let Some(e) = self.engaged.as_mut() {
            *e = autopilot_engaged(a);
        }
    }

    /// True while gated and no autopilot state is fresher than
    /// `timeouts.autopilot_ms` at `now_ns`: the planner holds.
    pub fn autopilot_stale(&self, now_ns: u64) -> bool {
        self.engaged.is_some()
            && !self
                .autopilot_ns
                .is_some_and(|t| stamp::check(t, now_ns, self.p.autopilot_timeout_ns).is_fresh())
    }

    /// Inputs (states, autopilot states) dropped so far because they were
    /// stamped beyond the future margin.
    pub fn future_stamps(&self) -> u64 {
        self.future_stamps
    }

    /// True while gated and the autopilot is not engaged.
    pub fn holding(&self) -> bool {
        self.engaged == Some(false)
    }

    /// Zero body and joint references stamped `stamp`.
    fn zero_refs(&self, stamp: u64) -> (BodyVelocityRef, JointVelocityRef) {
        let n = self.p.model.n_joints();
        let mut body = BodyVelocityRef::default();
        body.header.stamp_ns = stamp;
        let mut joints = JointVelocityRef {
            count: n as u64,
            ..Default::default()
        };
        joints.header.stamp_ns = stamp;
        (body, joints)
    }

    /// Zero references: the body hovers, the arm holds. Streaming them lets
    /// the MAVLink bridge request offboard mode.
    fn hold(&mut self, mut status: PlannerStatus, stamp: u64) -> Output {
        self.mission.interrupt();
        let (body, joints) = self.zero_refs(stamp);
        status.flags |= FLAG_AUTOPILOT_HOLD;
        status.published = 1;
        status.skip_reason = SkipReason::None.into();
        status.phase = self.mission.phase() as u64;
        Output {
            body: Some(body),
            joints: Some(joints),
            gripper: None,
            status,
        }
    }

    /// A planner for an airframe and a scenario's mission.
    pub fn from_config(a: &Airframe, m: &uam_config::Mission) -> Result<Self, PlannerError> {
        Ok(Self::new(PlannerParams::new(a, m)?))
    }

    /// The settings.
    pub fn params(&self) -> &PlannerParams {
        &self.p
    }

    /// The current mission phase.
    pub fn phase(&self) -> Phase {
        self.mission.phase()
    }

    /// The mission (setpoint, phase).
    pub fn mission(&self) -> &Mission {
        &self.mission
    }

    fn base_status(&self, stamp_ns: u64) -> PlannerStatus {
        let mut st = PlannerStatus {
            phase: self.mission.phase() as u64,
            mode: self.p.mode.wire().into(),
            backend: backend_number(self.solver.backend).into(),
            fallbacks: self.solver.fallbacks(),
            ..Default::default()
        };
        if self.mission.grasp_unconfirmed() {
            st.flags |= FLAG_GRASP_NOT_CONFIRMED;
        }
        st.header.stamp_ns = stamp_ns;
        st
    }

    /// The status to publish when no state arrived for the staleness timeout
    /// (`SkipReason::NoState`); `None` while states arrive.
    pub fn idle(&mut self, now_ns: u64) -> Option<PlannerStatus> {
        let quiet = self
            .last_input_ns
            .is_none_or(|t| now_ns.saturating_sub(t) > self.p.state_timeout_ns);
        if !quiet {
            return None;
        }
        self.mission.interrupt();
        let mut st = self.base_status(now_ns);
        st.skip_reason = SkipReason::NoState.into();
        Some(st)
    }

    /// A cycle that cannot plan. The mission pauses, and zero references
    /// stamped `now_ns` go out at once ([`FLAG_SAFETY_HOLD`]), except for a
    /// future-stamped state: that is not ours to act on (another client's
    /// clock), so it gets no actuator message at all.
    fn skipped(&mut self, mut status: PlannerStatus, reason: SkipReason, now_ns: u64) -> Output {
        self.mission.interrupt();
        status.skip_reason = reason.into();
        status.phase = self.mission.phase() as u64;
        let (body, joints) = if reason == SkipReason::StateFuture {
            (None, None)
        } else {
            status.flags |= FLAG_SAFETY_HOLD;
            let (b, j) = self.zero_refs(now_ns);
            (Some(b), Some(j))
        };
        Output {
            body,
            joints,
            gripper: None,
            status,
        }
    }

    /// One cycle: plans on `s`, received at `now_ns` in the service clock.
    pub fn step(&mut self, s: &UamState, now_ns: u64) -> Output {
        let mut t = Instant::now();
        self.stages = StageTimes::default();
        let out = self.plan(s, now_ns, &mut t);
        // The stage the cycle ended in: the decode when it did not reach
        // the model, else the checks.
        if self.stages.model_ns == 0 {
            self.stages.decode_ns = ns_since(&mut t);
        } else {
            self.stages.checks_ns = ns_since(&mut t);
        }
        out
    }

    /// [`Planner::step`], recording the stage times into `self.stages` up
    /// to the checks (`t`: the end of the last stage recorded).
    fn plan(&mut self, s: &UamState, now_ns: u64, t: &mut Instant) -> Output {
        self.last_input_ns = Some(now_ns);
        let stamp = s.header.stamp_ns;
        let status = self.base_status(stamp);
        if s.valid == 0 {
            return self.skipped(status, SkipReason::StateInvalid, now_ns);
        }
        match stamp::check(stamp, now_ns, self.p.state_timeout_ns) {
            Stamp::Fresh { .. } => {}
            Stamp::Stale { .. } => return self.skipped(status, SkipReason::StateStale, now_ns),
            Stamp::Future { .. } => {
                self.future_stamps += 1;
                return self.skipped(status, SkipReason::StateFuture, now_ns);
            }
        }
        if self.autopilot_stale(now_ns) {
            let mut status = status;
            status.flags |= FLAG_AUTOPILOT_STALE;
            return self.hold(status, stamp);
        }
        if self.holding() {
            return self.hold(status, stamp);
        }
        if let Some(saved) = self.pending_resume.take() {
            let (m, d) = resume::decide(saved, s, &self.p.phases, &self.scenario);
            self.mission = m;
            self.decision = Some(d);
        }
        let goal = self.mission.update(s);
        if !self.scenario.is_empty() {
            let phase = self.mission.phase();
            let due = self.last_saved.is_none_or(|(p, t)| {
                p != phase || stamp.saturating_sub(t) >= resume::SAVE_PERIOD_NS
            });
            if due {
                self.last_saved = Some((phase, stamp));
                self.to_save = Some(PendingSave {
                    mission: self.mission.clone(),
                    saved_at_ns: stamp,
                    ee_position_w_m: s.ee_position_w_m,
                    gripper_closed: self.mission.gripper_latched(),
                });
            }
        }
        let mut status = self.base_status(stamp);
        status.ee_error_m = goal.ee_error_m;
        self.stages.decode_ns = ns_since(t);
        let model = self.builder.evaluate(&self.p, s);
        // A non-zero model time marks the model stage as reached.
        self.stages.model_ns = ns_since(t).max(1);
        let tasks = match model.and_then(|()| self.builder.assemble(&self.p, s, &goal)) {
            Ok(t) => t,
            Err(e) => {
                tracing::debug!("tasks: {e}");
                return self.skipped(status, SkipReason::StateInvalid, now_ns);
            }
        };
        self.stages.tasks_ns = ns_since(t);
        status.sigma_l = tasks.sigma_l;
        status.sigma_g = tasks.sigma_g;
        status.cog_shift_m = tasks.sigma_g.sqrt();
        if tasks.near_singular {
            status.flags |= FLAG_EE_NEAR_SINGULAR;
        }
        let solved = self.solver.solve_into(&tasks.problem, &mut self.solution);
        self.stages.solve_ns = ns_since(t);
        let sol = &self.solution;
        if solved.is_err() || sol.status == Status::Failed {
            return self.skipped(status, SkipReason::SolverFailed, now_ns);
        }
        status.backend = backend_number(sol.backend).into();
        status.fallbacks = sol.fallbacks;
        status.solve_time_us = sol.solve_time.as_secs_f64() * 1e6;
        status.level_count = sol.levels.len().min(MAX_LEVELS) as u64;
        for (r, l) in status.residual_norm.iter_mut().zip(&sol.levels) {
            *r = l.residual_norm;
        }
        status.iterations = sol.levels.iter().map(|l| u64::from(l.iterations)).sum();
        for &i in &sol.active_bounds {
            if i < 64 {
                status.active_bounds_mask |= 1 << i;
            }
        }
        if sol.status == Status::Inaccurate {
            status.flags |= FLAG_INACCURATE;
        }
        let pr = &tasks.problem;
        // ξ_c on the stack: 4 body rates and at most MAX_JOINTS joint rates.
        let mut xs = [0.0; 4 + MAX_JOINTS];
        if sol.x.len() != pr.n || pr.n > xs.len() || sol.x.iter().any(|v| !v.is_finite()) {
            return self.skipped(status, SkipReason::BadSolution, now_ns);
        }
        let x = &mut xs[..pr.n];
        x.copy_from_slice(sol.x.as_slice());
        let violation = (0..pr.n)
            .map(|i| (pr.lower[i] - x[i]).max(x[i] - pr.upper[i]).max(0.0))
            .fold(0.0, f64::max);
        if self.p.mode == PlannerMode::Nsb {
            // The baseline as it is: its bound violations stay visible downstream.
            if violation > 0.0 {
                status.flags |= FLAG_BOX_VIOLATED;
            }
        } else {
            if violation > BOX_TOLERANCE {
                return self.skipped(status, SkipReason::BadSolution, now_ns);
            }
            for (i, v) in x.iter_mut().enumerate() {
                *v = v.clamp(pr.lower[i], pr.upper[i]);
            }
        }

        let n = self.p.model.n_joints();
        let mut body = BodyVelocityRef {
            velocity_w_mps: [x[0], x[1], x[2]],
            yaw_rate_radps: x[3],
            ..Default::default()
        };
        body.header.stamp_ns = stamp;
        let mut joints = JointVelocityRef {
            count: n as u64,
            ..Default::default()
        };
        joints.qdot_radps[..n].copy_from_slice(&x[4..4 + n]);
        joints.header.stamp_ns = stamp;
        // Only a close is ever commanded: opening would be an explicit
        // mission transition (this mission has none), never a default, so
        // a (re)started planner cannot drop what the gripper holds.
        let close = goal.gripper_close;
        let due = close
            && match self.gripper {
                None => true,
                Some((c, t)) => c != close || now_ns.saturating_sub(t) >= self.p.gripper_period_ns,
            };
        let gripper = due.then(|| {
            self.gripper = Some((close, now_ns));
            let mut g = GripperCmd {
                close: u64::from(close),
                ..Default::default()
            };
            g.header.stamp_ns = stamp;
            g
        });
        status.published = 1;
        status.skip_reason = SkipReason::None.into();
        Output {
            body: Some(body),
            joints: Some(joints),
            gripper,
            status,
        }
    }
}
