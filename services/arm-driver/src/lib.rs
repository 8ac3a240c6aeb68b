//! Arm servo driver service of the UAM flight stack.
//!
//! The pure core of the driver: it integrates the planner's joint-rate
//! references into goal positions at the bus rate (`goal += q̇·dt`, the
//! paper's Arm Control, Section V-A), clamps the rates to their bounds and
//! the goals to the joint limits (both narrowed to the fixed envelope of
//! [`envelope`], which no airframe widens), rejects non-finite or mis-sized
//! references (counted), and holds the last goal when the reference is
//! older than the staleness timeout (100 ms by default). The service shell
//! wires it to the IPC ports and to a `uam_servo_bus::ServoBus`.
//!
//! | direction | topic | type | use |
//! |---|---|---|---|
//! | in | `plan/joint_velocity` | `JointVelocityRef` | [`ArmDriverCore::on_reference`] |
//! | in | `plan/gripper` | `GripperCmd` | gripper servo's goal (fresh commands only) |
//! | out | `arm/joint_state` | `JointState` | measured joints each bus cycle, goals from [`ArmDriverCore::goals`] |
//! | out | `trace/hops` | `HopTrace` | after each bus write |
//! | out | `health/arm-driver` | `Health` | state, detail, flags and counters below |
//!
//! [`driver::ArmDriver`] writes the goals as soon as a reference arrives
//! ([`ArmDriver::write_reference`]: integrate to now, `write_goals`), and
//! runs one bus cycle per timer tick at `arm.bus.rate_hz` in the service
//! clock ([`ArmDriver::cycle`]): unless a reference was written since the
//! previous cycle, [`ArmDriverCore::step`] → `write_goals` (this holds the
//! goals when references stop or go stale); then `read_states` →
//! `arm/joint_state`. The state reads stay periodic whatever the
//! references do. Two goal writes start at least the write spacing apart
//! ([`spec::bus_timing`]: goal writes and state reads together take at
//! most half of the bus's time at its baud rate, and writes go out at most
//! at 1 kHz; see `uam_servo_bus::bus::timing`); a reference that comes
//! sooner waits for the rest of the spacing, and the references that
//! arrive meanwhile are written together as the latest. After each write
//! of a reference a `HopTrace` follows (the reference's trace plus this
//! driver's hop, sent at the time `write_goals` returned); the next joint
//! state carries the same trace, and otherwise starts a trace of its own.
//! [`spec::bus_spec`] and [`spec::core_config`] read the airframe.
//!
//! Health counters (since start): [`uam_msgs::counters::ArmDriver`], in
//! slot order bus cycles, answers dropped for a bad CRC or malformed
//! packets/frames (and status packets reporting an instruction error),
//! servo answers that timed out (per servo, per cycle), requests retried
//! within a cycle, the bit mask of the joints whose servo is flagged silent
//! (current), references rejected (non-finite or wrong joint count), cycles
//! that held the goals on a stale reference, bus calls that failed (I/O,
//! adapter rejections).
//!
//! Health flags: bit 0 stale reference (holding), bit 1 no reference yet,
//! bit 2 a servo did not answer in the last cycle, bit 3 the last bus call
//! failed, bit 4 a servo reports a hardware alert, bit 5 a servo was found
//! with its output off and brought back up in place (since start), bit 6
//! the bus device is gone (reopening), bit 7 a servo shut down on a
//! hardware error, bit 8 the configured gripper servo did not answer.
//! Degraded when any of bits 0, 2, 3, 4, 6, 7, 8 is set; the
//! detail names it ("hw error: ids [2] 0x20; no answer: ids [3]", at most
//! 48 bytes).
//!
//! `arm/joint_state`'s `servo_ok_mask` has bit i set only when joint i's
//! servo answered in this cycle and is known to be up (torque on / MIT
//! mode, no hardware shutdown); the positions of the others are their last
//! good values and must not be taken as measured.
//!
//! The gripper (`arm.gripper`, a Dynamixel servo on the arm's bus): a
//! `plan/gripper` command is taken at the next cycle if it is fresh then
//! (the references' staleness rule; stale or future-stamped ones are
//! dropped and leave the goal as it was), and its goal (`closed_rad` or
//! `open_rad`) rides in the cycle's Sync Write; at start its goal is where
//! it stands. Each cycle reads its position and current:
//! `gripper_closed` is the command in force, `gripper_holding` the
//! measured hold (stopped short of closed at the current limit for
//! [`driver::HOLD_CYCLES`] cycles). Without a gripper servo (an AK bus)
//! `gripper_configured` is 0 and nothing is measured.
//!
//! Stops: [`stop::on_stop`] decides whether a stopping driver releases the
//! servos; by default it holds them where they are (torque on).

pub mod driver;
pub mod envelope;
pub mod reopen;
pub mod spec;
pub mod stop;

use uam_msgs::stamp;

pub use driver::{ArmDriver, CycleOutput, DriverError, DriverHealth};
pub use reopen::Backoff;
pub use spec::{bus_spec, bus_timing, core_config};
pub use stop::{Release, on_stop};

/// Default staleness timeout of the joint-rate reference: 100 ms.
pub const DEFAULT_STALE_TIMEOUT_NS: u64 = 100_000_000;
/// Default largest integration step: a longer gap (a stalled cycle) is
/// integrated as this long, so a late cycle cannot make the goal jump.
pub const DEFAULT_MAX_DT_S: f64 = 0.05;

/// Errors of the driver core.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoreError {
    /// A configuration value is inconsistent (message says which).
    #[error("invalid arm driver configuration: {0}")]
    Config(String),
    /// A vector has the wrong number of joints.
    #[error("expected {expected} joints, got {got}")]
    WrongCount {
        /// Joints configured.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A value was NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
}

/// Limits and timing of the core.
#[derive(Debug, Clone, PartialEq)]
pub struct CoreConfig {
    /// Lower joint limits, rad.
    pub q_min_rad: Vec<f64>,
    /// Upper joint limits, rad (≥ lower; equal locks the joint).
    pub q_max_rad: Vec<f64>,
    /// Lower rate bounds, rad/s (≤ 0).
    pub qdot_min_radps: Vec<f64>,
    /// Upper rate bounds, rad/s (≥ 0).
    pub qdot_max_radps: Vec<f64>,
    /// A reference whose stamp differs from now by more than this is stale.
    pub stale_timeout_ns: u64,
    /// Largest integration step, s.
    pub max_dt_s: f64,
}

impl CoreConfig {
    /// Limits with the default timeout and step cap.
    pub fn new(
        q_min_rad: Vec<f64>,
        q_max_rad: Vec<f64>,
        qdot_min_radps: Vec<f64>,
        qdot_max_radps: Vec<f64>,
    ) -> Self {
        Self {
            q_min_rad,
            q_max_rad,
            qdot_min_radps,
            qdot_max_radps,
            stale_timeout_ns: DEFAULT_STALE_TIMEOUT_NS,
            max_dt_s: DEFAULT_MAX_DT_S,
        }
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.q_min_rad.len()
    }

    /// Checks lengths, finiteness and ordering of every bound.
    pub fn validate(&self) -> Result<(), CoreError> {
        let n = self.joints();
        if n == 0 {
            return Err(CoreError::Config("no joints".into()));
        }
        for (name, v) in [
            ("q_max_rad", &self.q_max_rad),
            ("qdot_min_radps", &self.qdot_min_radps),
            ("qdot_max_radps", &self.qdot_max_radps),
        ] {
            if v.len() != n {
                return Err(CoreError::Config(format!(
                    "{name} has {} entries, expected {n}",
                    v.len()
                )));
            }
        }
        for i in 0..n {
            let (lo, hi) = (self.q_min_rad[i], self.q_max_rad[i]);
            let (vlo, vhi) = (self.qdot_min_radps[i], self.qdot_max_radps[i]);
            if ![lo, hi, vlo, vhi].iter().all(|x| x.is_finite()) {
                return Err(CoreError::Config(format!(
                    "joint {i}: bounds must be finite"
                )));
            }
            if lo > hi || vlo > 0.0 || vhi < 0.0 {
                return Err(CoreError::Config(format!(
                    "joint {i}: need q_min ≤ q_max and qdot_min ≤ 0 ≤ qdot_max"
                )));
            }
        }
        if !(self.max_dt_s.is_finite() && self.max_dt_s > 0.0) {
            return Err(CoreError::Config("max_dt_s must be positive".into()));
        }
        if self.stale_timeout_ns == 0 {
            return Err(CoreError::Config(
                "stale_timeout_ns must be positive".into(),
            ));
        }
        Ok(())
    }
}

/// Freshness of the joint-rate reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefStatus {
    /// No valid reference has arrived yet: the goals hold.
    NeverReceived,
    /// The last reference is within the timeout: the goals integrate it.
    Fresh,
    /// The last reference is too old (or stamped too far ahead): the goals hold.
    Stale,
}

/// What the core has counted since it started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CoreCounters {
    /// References accepted.
    pub accepted: u64,
    /// References rejected for a NaN or infinite rate.
    pub rejected_non_finite: u64,
    /// References rejected for a wrong joint count.
    pub rejected_count: u64,
    /// Accepted references with at least one rate clamped to its bound.
    pub rate_clamped: u64,
    /// Steps in which at least one goal was clamped to a joint limit.
    pub position_clamped: u64,
    /// Steps that held the goals because the reference was stale.
    pub stale_steps: u64,
    /// Steps whose dt was cut to `max_dt_s` (or ignored as non-finite/negative).
    pub dt_clamped: u64,
}

/// The driver core: reference in, goal positions out.
#[derive(Debug, Clone)]
pub struct ArmDriverCore {
    cfg: CoreConfig,
    goal: Vec<f64>,
    qdot: Vec<f64>,
    ref_stamp_ns: Option<u64>,
    counters: CoreCounters,
}

impl ArmDriverCore {
    /// A core whose goals start at `initial_q_rad` (normally the first
    /// measured joint positions), clamped into the joint limits. The limits,
    /// rate bounds and staleness are first narrowed to the fixed envelope
    /// ([`envelope::within_envelope`]).
    pub fn new(cfg: CoreConfig, initial_q_rad: &[f64]) -> Result<Self, CoreError> {
        cfg.validate()?;
        let cfg = envelope::within_envelope(cfg);
        let n = cfg.joints();
        let mut core = Self {
            goal: vec![0.0; n],
            qdot: vec![0.0; n],
            ref_stamp_ns: None,
            counters: CoreCounters::default(),
            cfg,
        };
        core.reseed(initial_q_rad)?;
        Ok(core)
    }

    /// Sets joint `i`'s goal to `q_rad` (clamped into its limits), e.g. when
    /// its servo is brought back up where it stands.
    pub fn reseed_joint(&mut self, i: usize, q_rad: f64) -> Result<(), CoreError> {
        let n = self.goal.len();
        if i >= n {
            return Err(CoreError::WrongCount {
                expected: n,
                got: i + 1,
            });
        }
        if !q_rad.is_finite() {
            return Err(CoreError::NonFinite("joint position"));
        }
        self.goal[i] = q_rad.clamp(self.cfg.q_min_rad[i], self.cfg.q_max_rad[i]);
        Ok(())
    }

    /// Sets the goals to `q_rad` (clamped into the limits), e.g. after a bus restart.
    pub fn reseed(&mut self, q_rad: &[f64]) -> Result<(), CoreError> {
        self.check(q_rad)?;
        for (i, (g, &q)) in self.goal.iter_mut().zip(q_rad).enumerate() {
            *g = q.clamp(self.cfg.q_min_rad[i], self.cfg.q_max_rad[i]);
        }
        Ok(())
    }

    fn check(&self, v: &[f64]) -> Result<(), CoreError> {
        if v.len() != self.goal.len() {
            return Err(CoreError::WrongCount {
                expected: self.goal.len(),
                got: v.len(),
            });
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(CoreError::NonFinite("joint vector"));
        }
        Ok(())
    }

    /// Takes a joint-rate reference stamped `stamp_ns` (the sample time of
    /// the state it was computed from). Rates are clamped to their bounds.
    /// A non-finite or mis-sized reference is rejected and counted; the
    /// previous reference stays in force (and goes stale in its own time).
    pub fn on_reference(&mut self, stamp_ns: u64, qdot_radps: &[f64]) -> Result<(), CoreError> {
        match self.check(qdot_radps) {
            Err(e @ CoreError::WrongCount { .. }) => {
                self.counters.rejected_count += 1;
                return Err(e);
            }
            Err(e) => {
                self.counters.rejected_non_finite += 1;
                return Err(e);
            }
            Ok(()) => {}
        }
        let mut clamped = false;
        for (i, (r, &v)) in self.qdot.iter_mut().zip(qdot_radps).enumerate() {
            let c = v.clamp(self.cfg.qdot_min_radps[i], self.cfg.qdot_max_radps[i]);
            clamped |= c != v;
            *r = c;
        }
        if clamped {
            self.counters.rate_clamped += 1;
        }
        self.counters.accepted += 1;
        self.ref_stamp_ns = Some(stamp_ns);
        Ok(())
    }

    /// Freshness of the reference at time `now_ns` (same clock as the
    /// stamps), by the stack's one stamp rule ([`uam_msgs::stamp::check`]):
    /// older than the timeout, or stamped more than
    /// [`uam_msgs::stamp::FUTURE_MARGIN_NS`] ahead, is stale.
    pub fn status(&self, now_ns: u64) -> RefStatus {
        match self.ref_stamp_ns {
            None => RefStatus::NeverReceived,
            Some(t) if stamp::check(t, now_ns, self.cfg.stale_timeout_ns).is_fresh() => {
                RefStatus::Fresh
            }
            Some(_) => RefStatus::Stale,
        }
    }

    /// Age of the reference at `now_ns` (0 if stamped ahead), if any arrived.
    pub fn reference_age_ns(&self, now_ns: u64) -> Option<u64> {
        self.ref_stamp_ns.map(|t| now_ns.saturating_sub(t))
    }

    /// One bus cycle: integrates the reference over `dt_s` if it is fresh at
    /// `now_ns`, else holds. Returns the status used; read the result with
    /// [`ArmDriverCore::goals`].
    pub fn step(&mut self, now_ns: u64, dt_s: f64) -> RefStatus {
        let status = self.status(now_ns);
        match status {
            RefStatus::Fresh => {}
            RefStatus::Stale => {
                self.counters.stale_steps += 1;
                return status;
            }
            RefStatus::NeverReceived => return status,
        }
        let dt = if !(dt_s.is_finite() && dt_s >= 0.0) {
            self.counters.dt_clamped += 1;
            0.0
        } else if dt_s > self.cfg.max_dt_s {
            self.counters.dt_clamped += 1;
            self.cfg.max_dt_s
        } else {
            dt_s
        };
        let mut clamped = false;
        for (i, g) in self.goal.iter_mut().enumerate() {
            let next = *g + self.qdot[i] * dt;
            let c = next.clamp(self.cfg.q_min_rad[i], self.cfg.q_max_rad[i]);
            clamped |= c != next;
            *g = c;
        }
        if clamped {
            self.counters.position_clamped += 1;
        }
        status
    }

    /// Goal positions to write to the bus, rad.
    pub fn goals(&self) -> &[f64] {
        &self.goal
    }

    /// The reference rates in force (after clamping), rad/s.
    pub fn reference(&self) -> &[f64] {
        &self.qdot
    }

    /// Counters since start.
    pub fn counters(&self) -> CoreCounters {
        self.counters
    }

    /// The configuration.
    pub fn config(&self) -> &CoreConfig {
        &self.cfg
    }
}

#[cfg(test)]
mod tests;
