//! The driver's bus cycle: reference in, goals written, measurements read,
//! joint state and hop trace out. No IPC here: the binary feeds it the
//! received messages and publishes what it returns.

use uam_msgs::{
    GripperCmd, HopTrace, JointState, JointVelocityRef, MAX_JOINTS, NodeId, ServiceState, Trace,
};
use uam_runtime::{mono_ns, trace};
use uam_servo_bus::{BusStats, JointReading, ServoBus};

use crate::{ArmDriverCore, CoreConfig, CoreError, RefStatus};

/// Health counter slots (`Health::counters`).
pub mod counter {
    /// Bus cycles run by the driver.
    pub const BUS_CYCLES: usize = 0;
    /// Answers dropped for a bad CRC, plus malformed packets or frames.
    pub const CRC_ERRORS: usize = 1;
    /// Servo answers that did not arrive in time.
    pub const TIMEOUTS: usize = 2;
    /// Requests repeated within a cycle.
    pub const RETRIES: usize = 3;
    /// Bit i set while joint i's servo is flagged silent.
    pub const SILENT_MASK: usize = 4;
    /// References rejected (non-finite rate or wrong joint count).
    pub const REJECTED_REFS: usize = 5;
    /// Cycles that held the goals because the reference was stale.
    pub const STALE_STEPS: usize = 6;
    /// Bus calls that failed outright (I/O errors, adapter rejections).
    pub const BUS_ERRORS: usize = 7;
}

/// Health flag bits (`Health::flags`).
pub mod flag {
    /// The reference is stale: the goals hold.
    pub const STALE: u64 = 1 << 0;
    /// No reference has arrived yet.
    pub const NO_REFERENCE: u64 = 1 << 1;
    /// At least one servo did not answer in the last cycle.
    pub const SERVO_MISSING: u64 = 1 << 2;
    /// The last bus call failed.
    pub const BUS_ERROR: u64 = 1 << 3;
}

/// The reference received last, kept for its trace until a cycle uses it.
#[derive(Debug, Clone, Copy)]
struct PendingRef {
    trace: Trace,
    recv_ns: u64,
    seq: u64,
}

/// What one bus cycle produced.
#[derive(Debug, Clone)]
pub struct CycleOutput {
    /// The measured joints, for `arm/joint_state`.
    pub state: JointState,
    /// For `trace/hops`: present when a fresh reference was written.
    pub hop: Option<HopTrace>,
    /// Reference status used in this cycle.
    pub status: RefStatus,
}

/// Health of the driver, for `health/arm-driver`.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverHealth {
    /// Ok or Degraded.
    pub state: ServiceState,
    /// Short text, most important first ("stale refs: holding; no answer: ids [3]").
    pub detail: String,
    /// See [`counter`].
    pub counters: [u64; 8],
    /// See [`flag`].
    pub flags: u64,
}

/// The limits pulled in by half the bus's goal step, so that a goal
/// rounded on the wire never lies beyond a limit. A locked joint (or a
/// range narrower than one step) keeps its midpoint.
fn inside_resolution(mut cfg: CoreConfig, bus: &dyn ServoBus) -> CoreConfig {
    for i in 0..cfg.joints() {
        let half = 0.5 * bus.goal_resolution_rad(i).abs();
        let (lo, hi) = (cfg.q_min_rad[i], cfg.q_max_rad[i]);
        if !half.is_finite() || half == 0.0 {
            continue;
        }
        if hi - lo > 2.0 * half {
            cfg.q_min_rad[i] = lo + half;
            cfg.q_max_rad[i] = hi - half;
        } else {
            let mid = 0.5 * (lo + hi);
            cfg.q_min_rad[i] = mid;
            cfg.q_max_rad[i] = mid;
        }
    }
    cfg
}

/// The arm driver: a core and a bus.
pub struct ArmDriver {
    bus: Box<dyn ServoBus>,
    core: ArmDriverCore,
    period_s: f64,
    last_cycle_ns: Option<u64>,
    pending: Option<PendingRef>,
    gripper_closed: bool,
    seeded: Vec<bool>,
    status: RefStatus,
    ok_mask: u64,
    bus_errors: u64,
    last_error: Option<String>,
    cycles: u64,
    trace_ids: u64,
    last_readings: Vec<JointReading>,
}

impl std::fmt::Debug for ArmDriver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArmDriver")
            .field("goals", &self.core.goals())
            .field("ok_mask", &self.ok_mask)
            .finish()
    }
}

impl ArmDriver {
    /// Brings the bus up (torque on / MIT mode) and seeds the goals with
    /// the measured positions. Servos that do not answer are reported in
    /// the health, not fatal; their goals are seeded from their first
    /// answer. Only an I/O failure of the bus is an error here.
    pub fn start(
        mut bus: Box<dyn ServoBus>,
        cfg: CoreConfig,
        rate_hz: f64,
    ) -> Result<Self, DriverError> {
        let n = cfg.joints();
        if bus.joint_count() != n || n > MAX_JOINTS {
            return Err(DriverError::Core(CoreError::WrongCount {
                expected: n,
                got: bus.joint_count(),
            }));
        }
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(DriverError::Core(CoreError::Config(format!(
                "bus rate must be positive, got {rate_hz}"
            ))));
        }
        let mut last_error = None;
        match bus.start() {
            Ok(()) => {}
            Err(uam_servo_bus::Error::NoServo(ids)) => {
                last_error = Some(format!("no servo answered at start (ids {ids:?})"));
            }
            Err(e) => return Err(DriverError::Bus(e)),
        }
        let cfg = inside_resolution(cfg, bus.as_ref());
        let core = ArmDriverCore::new(cfg, &vec![0.0; n])?;
        let mut d = Self {
            bus,
            core,
            period_s: 1.0 / rate_hz,
            last_cycle_ns: None,
            pending: None,
            gripper_closed: false,
            seeded: vec![false; n],
            status: RefStatus::NeverReceived,
            ok_mask: 0,
            bus_errors: 0,
            last_error,
            cycles: 0,
            trace_ids: 0,
            last_readings: vec![JointReading::default(); n],
        };
        let readings = d.bus.read_states().map_err(DriverError::Bus)?;
        d.seed(&readings);
        d.last_readings = readings;
        Ok(d)
    }

    /// Seeds the goal of every joint that answered for the first time.
    fn seed(&mut self, readings: &[JointReading]) {
        let mut goals = self.core.goals().to_vec();
        let mut changed = false;
        for (i, r) in readings.iter().enumerate() {
            if r.ok && !self.seeded[i] && r.position_rad.is_finite() {
                goals[i] = r.position_rad;
                self.seeded[i] = true;
                changed = true;
            }
        }
        if changed {
            // Finite, right length: reseed cannot fail.
            let _ = self.core.reseed(&goals);
        }
        self.ok_mask = mask(readings);
    }

    /// Takes a joint-rate reference received at monotonic `recv_ns`.
    /// Rejected references (non-finite, wrong count) are counted and leave
    /// the previous one in force.
    pub fn on_reference(&mut self, r: &JointVelocityRef, recv_ns: u64) -> Result<(), CoreError> {
        let n = usize::try_from(r.count).unwrap_or(usize::MAX);
        let rates = r.qdot_radps.get(..n).unwrap_or(&r.qdot_radps[..]);
        let rates = if n > MAX_JOINTS { &[][..] } else { rates };
        self.core.on_reference(r.header.stamp_ns, rates)?;
        self.pending = Some(PendingRef {
            trace: r.header.trace,
            recv_ns,
            seq: r.header.seq,
        });
        Ok(())
    }

    /// Takes a gripper command; reported in the next joint states.
    pub fn on_gripper(&mut self, g: &GripperCmd) {
        self.gripper_closed = g.close != 0;
    }

    /// One bus cycle at service time `now_ns`: integrate (over the time
    /// since the last cycle, one period for the first), write the goals,
    /// read the joints.
    pub fn cycle(&mut self, now_ns: u64) -> CycleOutput {
        let dt = match self.last_cycle_ns {
            Some(t) => now_ns.saturating_sub(t) as f64 * 1e-9,
            None => self.period_s,
        };
        self.last_cycle_ns = Some(now_ns);
        self.cycles += 1;
        self.status = self.core.step(now_ns, dt);
        let used = match self.status {
            RefStatus::Fresh => self.pending.take(),
            _ => None,
        };
        let mut hop = None;
        let mut state_trace = None;
        match self.bus.write_goals(self.core.goals()) {
            Ok(()) => {
                let wire = mono_ns();
                if let Some(p) = used {
                    let t = trace::forward(&p.trace, NodeId::ArmDriver, p.recv_ns, wire);
                    let mut h = HopTrace {
                        sink: NodeId::ArmDriver as u64,
                        wire_ns: wire,
                        ref_seq: p.seq,
                        ..Default::default()
                    };
                    h.header.stamp_ns = now_ns;
                    h.header.trace = t;
                    hop = Some(h);
                    state_trace = Some(p);
                }
                self.last_error = None;
            }
            Err(e) => self.bus_failed(format!("write: {e}")),
        }
        let readings = match self.bus.read_states() {
            Ok(r) => r,
            Err(e) => {
                self.bus_failed(format!("read: {e}"));
                // The last measurement, marked as not answered.
                self.last_readings
                    .iter()
                    .map(|r| JointReading { ok: false, ..*r })
                    .collect()
            }
        };
        self.seed(&readings);
        self.last_readings.clone_from(&readings);
        let mut s = JointState {
            count: self.core.config().joints() as u64,
            servo_ok_mask: self.ok_mask,
            gripper_closed: u64::from(self.gripper_closed),
            ..Default::default()
        };
        for (i, r) in readings.iter().enumerate().take(MAX_JOINTS) {
            s.q_rad[i] = r.position_rad;
            s.qdot_radps[i] = r.velocity_radps;
        }
        for (i, g) in self.core.goals().iter().enumerate().take(MAX_JOINTS) {
            s.goal_rad[i] = *g;
        }
        s.header.stamp_ns = now_ns;
        let send = mono_ns();
        s.header.trace = match state_trace {
            Some(p) => trace::forward(&p.trace, NodeId::ArmDriver, p.recv_ns, send),
            None => {
                self.trace_ids += 1;
                trace::start(self.trace_ids, NodeId::ArmDriver, send, send)
            }
        };
        CycleOutput {
            state: s,
            hop,
            status: self.status,
        }
    }

    fn bus_failed(&mut self, what: String) {
        self.bus_errors += 1;
        tracing::debug!("bus {what}");
        self.last_error = Some(what);
    }

    /// Health after the last cycle.
    pub fn health(&self) -> DriverHealth {
        let bus = self.bus.stats();
        let core = self.core.counters();
        let n = self.core.config().joints();
        let all = if n >= 64 { u64::MAX } else { (1u64 << n) - 1 };
        let mut c = [0u64; 8];
        c[counter::BUS_CYCLES] = self.cycles;
        c[counter::CRC_ERRORS] = bus.crc_errors + bus.malformed;
        c[counter::TIMEOUTS] = bus.timeouts;
        c[counter::RETRIES] = bus.retries;
        c[counter::SILENT_MASK] = silent_mask(&bus);
        c[counter::REJECTED_REFS] = core.rejected_non_finite + core.rejected_count;
        c[counter::STALE_STEPS] = core.stale_steps;
        c[counter::BUS_ERRORS] = self.bus_errors + bus.adapter_errors;
        let mut flags = 0;
        let mut parts: Vec<String> = Vec::new();
        match self.status {
            RefStatus::Stale => {
                flags |= flag::STALE;
                parts.push("stale refs: holding".into());
            }
            RefStatus::NeverReceived => flags |= flag::NO_REFERENCE,
            RefStatus::Fresh => {}
        }
        if self.ok_mask & all != all {
            flags |= flag::SERVO_MISSING;
            let ids: Vec<u8> = bus
                .servos
                .iter()
                .enumerate()
                .filter(|(i, _)| self.ok_mask & (1 << i) == 0)
                .map(|(_, s)| s.servo_id)
                .collect();
            parts.push(format!("no answer: ids {ids:?}"));
        }
        if let Some(e) = &self.last_error {
            flags |= flag::BUS_ERROR;
            parts.push(e.clone());
        }
        let degraded = flags & (flag::STALE | flag::SERVO_MISSING | flag::BUS_ERROR) != 0;
        if parts.is_empty() && flags & flag::NO_REFERENCE != 0 {
            parts.push("waiting for references".into());
        }
        DriverHealth {
            state: if degraded {
                ServiceState::Degraded
            } else {
                ServiceState::Ok
            },
            detail: parts.join("; "),
            counters: c,
            flags,
        }
    }

    /// The goals in force, rad.
    pub fn goals(&self) -> &[f64] {
        self.core.goals()
    }

    /// The bus counters.
    pub fn bus_stats(&self) -> BusStats {
        self.bus.stats()
    }

    /// The core (counters, reference).
    pub fn core(&self) -> &ArmDriverCore {
        &self.core
    }

    /// Releases the servos (torque off / exit MIT mode).
    pub fn stop(&mut self) -> Result<(), DriverError> {
        self.bus.stop().map_err(DriverError::Bus)
    }
}

fn mask(readings: &[JointReading]) -> u64 {
    readings
        .iter()
        .enumerate()
        .take(64)
        .filter(|(_, r)| r.ok)
        .fold(0, |m, (i, _)| m | (1 << i))
}

fn silent_mask(s: &BusStats) -> u64 {
    s.servos
        .iter()
        .enumerate()
        .take(64)
        .filter(|(_, s)| s.silent)
        .fold(0, |m, (i, _)| m | (1 << i))
}

/// Errors of the driver.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// The core refused its configuration or input.
    #[error(transparent)]
    Core(#[from] CoreError),
    /// The bus failed.
    #[error("servo bus: {0}")]
    Bus(uam_servo_bus::Error),
}

#[cfg(test)]
mod tests;
