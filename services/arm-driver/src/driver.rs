//! The driver's bus cycle: reference in, goals written, measurements read,
//! joint state and hop trace out. No IPC here: the binary feeds it the
//! received messages and publishes what it returns.

use uam_msgs::stamp;
use uam_msgs::{
    GripperCmd, HopTrace, JointState, JointVelocityRef, MAX_JOINTS, NodeId, ServiceState, Trace,
    counters,
};
use uam_runtime::{mono_ns, trace};
use uam_servo_bus::{BusStats, GripperConfig, GripperReading, JointReading, ServoBus, ServoCheck};

use crate::{ArmDriverCore, CoreConfig, CoreError, RefStatus};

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
    /// A servo reports a hardware alert (Dynamixel status error bit 0x80).
    pub const HARDWARE_ALERT: u64 = 1 << 4;
    /// A servo was found with its output off (a reboot) and was brought
    /// back up in place, at least once since start.
    pub const REPOWERED: u64 = 1 << 5;
    /// The bus device is gone; the driver is reopening it.
    pub const DEVICE_LOST: u64 = 1 << 6;
    /// A servo shut its output down on a hardware error (only a reboot
    /// clears it); its joint is not live.
    pub const SHUTDOWN: u64 = 1 << 7;
    /// The configured gripper servo did not answer in the last cycle.
    pub const GRIPPER_MISSING: u64 = 1 << 8;
}

/// Cycles in a row a measurement must look like a hold (see
/// [`GripperConfig::looks_held`]) before the joint state reports one.
pub const HOLD_CYCLES: u32 = 3;

/// Cycles between two low-rate servo checks (one joint per check).
pub const CHECK_EVERY_CYCLES: u64 = 10;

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
    /// The counters, by name; [`counters::ArmDriver::to_slots`] gives
    /// `Health::counters`.
    pub counters: counters::ArmDriver,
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
    /// Service time of the last integration step.
    last_step_ns: Option<u64>,
    /// A reference was written since the last cycle.
    written_since_cycle: bool,
    /// Monotonic time the last goal write started.
    last_write_mono: Option<u64>,
    write_spacing_ns: u64,
    pending: Option<PendingRef>,
    /// The last reference written since the previous joint state.
    unreported: Option<PendingRef>,
    writes: u64,
    spaced_writes: u64,
    /// The gripper servo on the bus, if any.
    gripper: Option<GripperConfig>,
    /// The gripper command received last (close, stamp), until a cycle
    /// takes it.
    gripper_cmd: Option<(bool, u64)>,
    /// The last gripper command taken fresh: the goal in force.
    gripper_closed: bool,
    /// Gripper commands dropped as stale or future-stamped.
    gripper_stale: u64,
    gripper_reading: GripperReading,
    hold_run: u32,
    seeded: Vec<bool>,
    status: RefStatus,
    ok_mask: u64,
    bus_errors: u64,
    last_error: Option<String>,
    cycles: u64,
    trace_ids: u64,
    last_readings: Vec<JointReading>,
    readings: Vec<JointReading>,
    /// Per joint: check its servo at the next answer (it missed a cycle,
    /// or has not been checked yet).
    needs_check: Vec<bool>,
    /// Per joint: its servo answered and its output is on.
    powered: Vec<bool>,
    ever_up: Vec<bool>,
    next_check: usize,
    repowered_mask: u64,
    repowers: u64,
    shutdown_errors: Vec<u8>,
    device_lost_since_ns: Option<u64>,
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
    /// Brings the bus up (each servo's goal set to its present position,
    /// then torque on / MIT mode) and seeds the goals with the measured
    /// positions. Servos that do not answer are reported in the health and
    /// brought up in place at their first answer; none answering is
    /// [`uam_servo_bus::Error::NoServo`], as is any I/O failure of the bus.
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
        bus.start().map_err(DriverError::Bus)?;
        let cfg = inside_resolution(cfg, bus.as_ref());
        let core = ArmDriverCore::new(cfg, &vec![0.0; n])?;
        let mut d = Self {
            bus,
            core,
            period_s: 1.0 / rate_hz,
            last_step_ns: None,
            written_since_cycle: false,
            last_write_mono: None,
            write_spacing_ns: 0,
            pending: None,
            unreported: None,
            writes: 0,
            spaced_writes: 0,
            gripper: None,
            gripper_cmd: None,
            gripper_closed: false,
            gripper_stale: 0,
            gripper_reading: GripperReading::default(),
            hold_run: 0,
            seeded: vec![false; n],
            status: RefStatus::NeverReceived,
            ok_mask: 0,
            bus_errors: 0,
            last_error: None,
            cycles: 0,
            trace_ids: 0,
            last_readings: vec![JointReading::default(); n],
            readings: Vec::with_capacity(n),
            needs_check: vec![true; n],
            powered: vec![false; n],
            ever_up: vec![false; n],
            next_check: 0,
            repowered_mask: 0,
            repowers: 0,
            shutdown_errors: vec![0; n],
            device_lost_since_ns: None,
        };
        d.gripper = d.bus.gripper();
        match d.gripper {
            Some(g) => tracing::info!(
                "gripper servo {} in current-based position control, limit {:.0} mA; its goal stays where it stands until a fresh command",
                g.servo_id,
                g.current_limit_ma
            ),
            None => tracing::info!(
                "no gripper servo configured: plan/gripper is reported as commanded, nothing measures or closes a gripper"
            ),
        }
        let readings = d.bus.read_states().map_err(DriverError::Bus)?.to_vec();
        // Started servos are up with their goal at their position.
        for (p, r) in d.powered.iter_mut().zip(&readings) {
            *p = r.ok;
        }
        d.ever_up.clone_from(&d.powered);
        d.needs_check.fill(false);
        for (c, r) in d.needs_check.iter_mut().zip(&readings) {
            *c = !r.ok;
        }
        d.seed(&readings);
        d.last_readings = readings;
        Ok(d)
    }

    /// Replaces a lost bus with a freshly opened one and brings it up as at
    /// start (goals re-seeded to the present positions, torque on). On
    /// failure the device stays lost.
    pub fn reattach(&mut self, mut bus: Box<dyn ServoBus>) -> Result<(), DriverError> {
        if bus.joint_count() != self.core.config().joints() {
            return Err(DriverError::Core(CoreError::WrongCount {
                expected: self.core.config().joints(),
                got: bus.joint_count(),
            }));
        }
        bus.start().map_err(DriverError::Bus)?;
        let readings = bus.read_states().map_err(DriverError::Bus)?.to_vec();
        self.bus = bus;
        let mut goals = self.core.goals().to_vec();
        for (i, r) in readings.iter().enumerate() {
            self.powered[i] = r.ok;
            self.ever_up[i] |= r.ok;
            self.needs_check[i] = !r.ok;
            if r.ok && r.position_rad.is_finite() {
                goals[i] = r.position_rad;
                self.seeded[i] = true;
            }
        }
        // Finite, right length: reseed cannot fail.
        let _ = self.core.reseed(&goals);
        self.ok_mask = self.live_mask(&readings);
        self.last_readings = readings;
        self.device_lost_since_ns = None;
        self.last_error = None;
        Ok(())
    }

    /// Since when (service clock) the bus device has been gone, if it is.
    pub fn device_lost_since(&self) -> Option<u64> {
        self.device_lost_since_ns
    }

    /// Checks one joint's servo and brings it back up in place when its
    /// output was found off without a hardware error (a reboot).
    fn supervise(&mut self, i: usize, now_ns: u64) {
        let c = match self.bus.check_servo(i) {
            Ok(c) => c,
            Err(e) => {
                self.bus_failed(format!("check: {e}"), &e, now_ns);
                return;
            }
        };
        self.needs_check[i] = !c.answered;
        let ServoCheck {
            answered,
            powered,
            hardware_error,
        } = c;
        if !answered {
            return;
        }
        self.shutdown_errors[i] = if powered { 0 } else { hardware_error };
        if powered {
            self.powered[i] = true;
            return;
        }
        self.powered[i] = false;
        if hardware_error != 0 {
            // Shut down: only a reboot clears it; reported, never forced.
            return;
        }
        match self.bus.power_up(i) {
            Ok(Some(q)) if q.is_finite() => {
                // Finite, in range: cannot fail.
                let _ = self.core.reseed_joint(i, q);
                self.seeded[i] = true;
                self.powered[i] = true;
                if self.ever_up[i] {
                    self.repowered_mask |= 1 << i;
                    self.repowers += 1;
                    tracing::warn!(
                        "servo {} found with its output off (rebooted?): goal re-seeded to {q:.4} rad, output on again",
                        self.servo_id(i)
                    );
                } else {
                    tracing::info!("servo {} up at {q:.4} rad", self.servo_id(i));
                }
                self.ever_up[i] = true;
            }
            Ok(_) => self.needs_check[i] = true,
            Err(e) => self.bus_failed(format!("power up: {e}"), &e, now_ns),
        }
    }

    fn servo_id(&self, i: usize) -> u8 {
        self.bus.stats().servos.get(i).map_or(0, |s| s.servo_id)
    }

    /// Joints whose servo answered and is known to be up.
    fn live_mask(&self, readings: &[JointReading]) -> u64 {
        readings
            .iter()
            .enumerate()
            .take(64)
            .filter(|(i, r)| r.ok && self.powered[*i] && self.shutdown_errors[*i] == 0)
            .fold(0, |m, (i, _)| m | (1 << i))
    }

    /// Seeds the goal of every joint that answered for the first time.
    fn seed(&mut self, readings: &[JointReading]) {
        let unseeded = readings
            .iter()
            .zip(&self.seeded)
            .any(|(r, s)| r.ok && !s && r.position_rad.is_finite());
        if !unseeded {
            self.ok_mask = self.live_mask(readings);
            return;
        }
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
        self.ok_mask = self.live_mask(readings);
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

    /// Takes a gripper command. The next cycle applies it if it is fresh
    /// then (the joint references' rule: not older than the staleness
    /// timeout, not stamped ahead beyond the margin): the gripper servo's
    /// goal becomes the closed or open angle and the joint states report
    /// it as commanded. A stale or future-stamped command is dropped and
    /// counted; the goal in force stays.
    pub fn on_gripper(&mut self, g: &GripperCmd) {
        self.gripper_cmd = Some((g.close != 0, g.header.stamp_ns));
    }

    /// Applies the gripper command received last, if it is fresh at `now_ns`.
    fn apply_gripper(&mut self, now_ns: u64) {
        let Some((close, stamp_ns)) = self.gripper_cmd.take() else {
            return;
        };
        let timeout = self.core.config().stale_timeout_ns;
        if !stamp::check(stamp_ns, now_ns, timeout).is_fresh() {
            self.gripper_stale += 1;
            tracing::debug!(
                "gripper command stamped {stamp_ns} dropped at {now_ns}: stale or ahead"
            );
            return;
        }
        if let Some(g) = self.gripper {
            let goal = if close { g.closed_rad } else { g.open_rad };
            if let Err(e) = self.bus.set_gripper_goal(goal) {
                tracing::warn!("gripper goal: {e}");
                return;
            }
        }
        if close != self.gripper_closed {
            tracing::info!(
                "gripper commanded {}",
                if close { "closed" } else { "open" }
            );
            self.hold_run = 0;
        }
        self.gripper_closed = close;
    }

    /// Measures the gripper and updates the hold count.
    fn read_gripper(&mut self, now_ns: u64) {
        let Some(g) = self.gripper else {
            return;
        };
        let r = match self.bus.read_gripper() {
            Ok(r) => r,
            Err(e) => {
                self.bus_failed(format!("gripper read: {e}"), &e, now_ns);
                GripperReading {
                    ok: false,
                    ..self.gripper_reading
                }
            }
        };
        self.hold_run = if self.gripper_closed && g.looks_held(&r) {
            self.hold_run.saturating_add(1)
        } else {
            0
        };
        self.gripper_reading = r;
    }

    /// Gripper commands dropped as stale or future-stamped, since start.
    pub fn gripper_commands_dropped(&self) -> u64 {
        self.gripper_stale
    }

    /// Sets the shortest wall time between the starts of two goal writes
    /// (see [`crate::spec::bus_timing`]); 0 (the default) spaces nothing.
    pub fn set_write_spacing(&mut self, spacing: std::time::Duration) {
        self.write_spacing_ns = spacing.as_nanos() as u64;
    }

    /// Goal writes sent, and those of them that waited for the bus's
    /// spacing first.
    pub fn write_counts(&self) -> (u64, u64) {
        (self.writes, self.spaced_writes)
    }

    /// Integrates the reference in force up to `now_ns` (one period for
    /// the first step).
    fn step(&mut self, now_ns: u64) {
        let dt = match self.last_step_ns {
            Some(t) => now_ns.saturating_sub(t) as f64 * 1e-9,
            None => self.period_s,
        };
        self.last_step_ns = Some(now_ns);
        self.status = self.core.step(now_ns, dt);
    }

    /// Waits until the bus allows the next goal write (at most the write
    /// spacing), then writes the goals in force. On success returns the
    /// monotonic time the write returned.
    fn write(&mut self, now_ns: u64) -> Option<u64> {
        if let Some(t) = self.last_write_mono {
            let due = t + self.write_spacing_ns;
            let mono = mono_ns();
            if mono < due {
                self.spaced_writes += 1;
                std::thread::sleep(std::time::Duration::from_nanos(due - mono));
            }
        }
        self.last_write_mono = Some(mono_ns());
        self.writes += 1;
        match self.bus.write_goals(self.core.goals()) {
            Ok(()) => {
                self.last_error = None;
                Some(mono_ns())
            }
            Err(e) => {
                self.bus_failed(format!("write: {e}"), &e, now_ns);
                None
            }
        }
    }

    /// The hop of a reference whose goals went on the wire at `wire`.
    fn hop(&mut self, p: PendingRef, now_ns: u64, wire: u64) -> HopTrace {
        let t = trace::forward(&p.trace, NodeId::ArmDriver, p.recv_ns, wire);
        let mut h = HopTrace {
            sink: NodeId::ArmDriver as u64,
            wire_ns: wire,
            ref_seq: p.seq,
            ..Default::default()
        };
        h.header.stamp_ns = now_ns;
        h.header.trace = t;
        self.unreported = Some(p);
        h
    }

    /// Writes the goals for the reference received last, at once: called
    /// when references arrive, so that a reference waits for the bus only
    /// (at most the write spacing), not for the next cycle. Integrates up
    /// to `now_ns` first. Nothing is written when no reference is pending,
    /// when it is stale (the cycle holds), or when the device is lost.
    /// Returns the hop for `trace/hops` when the write succeeded.
    pub fn write_reference(&mut self, now_ns: u64) -> Option<HopTrace> {
        if self.pending.is_none() || self.device_lost_since_ns.is_some() {
            return None;
        }
        self.step(now_ns);
        if self.status != RefStatus::Fresh {
            self.pending = None;
            return None;
        }
        let p = self.pending.take()?;
        self.written_since_cycle = true;
        let wire = self.write(now_ns)?;
        Some(self.hop(p, now_ns, wire))
    }

    /// One bus cycle at service time `now_ns`, at the bus rate: unless a
    /// reference was written since the previous cycle (by
    /// [`write_reference`](Self::write_reference)), integrate and write
    /// the goals (holding them on a stale reference); then read the joints.
    pub fn cycle(&mut self, now_ns: u64) -> CycleOutput {
        self.cycles += 1;
        let written = std::mem::take(&mut self.written_since_cycle);
        let mut hop = None;
        if self.device_lost_since_ns.is_some() {
            self.step(now_ns);
            self.pending = None;
            return self.lost_output(now_ns);
        }
        self.apply_gripper(now_ns);
        if !written {
            self.step(now_ns);
            let used = match self.status {
                RefStatus::Fresh => self.pending.take(),
                _ => None,
            };
            if let Some(wire) = self.write(now_ns)
                && let Some(p) = used
            {
                hop = Some(self.hop(p, now_ns, wire));
            }
        }
        let state_trace = self.unreported.take();
        // The readings go through a buffer of the driver's own, so that a
        // steady cycle allocates nothing.
        let mut readings = std::mem::take(&mut self.readings);
        readings.clear();
        match self.bus.read_states() {
            Ok(r) => readings.extend_from_slice(r),
            Err(e) => {
                self.bus_failed(format!("read: {e}"), &e, now_ns);
                // The last measurement, marked as not answered.
                readings.extend(
                    self.last_readings
                        .iter()
                        .map(|r| JointReading { ok: false, ..*r }),
                );
            }
        }
        if self.device_lost_since_ns.is_none() {
            self.check_servos(&readings, now_ns);
        }
        if self.device_lost_since_ns.is_none() {
            self.read_gripper(now_ns);
        }
        self.seed(&readings);
        self.last_readings.clone_from(&readings);
        let out = self.joint_state(&readings, now_ns, state_trace, hop);
        self.readings = readings;
        out
    }

    /// The checks of this cycle: every joint that answered again after a
    /// miss (or has never been checked), and one joint in turn every
    /// [`CHECK_EVERY_CYCLES`] cycles.
    fn check_servos(&mut self, readings: &[JointReading], now_ns: u64) {
        let n = readings.len();
        for (i, r) in readings.iter().enumerate() {
            if !r.ok {
                self.needs_check[i] = true;
            } else if self.needs_check[i] {
                self.supervise(i, now_ns);
            }
        }
        if n > 0 && self.cycles.is_multiple_of(CHECK_EVERY_CYCLES) {
            let i = self.next_check % n;
            self.next_check = (i + 1) % n;
            if readings[i].ok {
                self.supervise(i, now_ns);
            }
        }
    }

    /// The output of a cycle without a device: every joint not answered.
    fn lost_output(&mut self, now_ns: u64) -> CycleOutput {
        let readings: Vec<JointReading> = self
            .last_readings
            .iter()
            .map(|r| JointReading { ok: false, ..*r })
            .collect();
        self.ok_mask = 0;
        self.needs_check.fill(true);
        self.gripper_reading.ok = false;
        self.hold_run = 0;
        self.joint_state(&readings, now_ns, None, None)
    }

    fn joint_state(
        &mut self,
        readings: &[JointReading],
        now_ns: u64,
        state_trace: Option<PendingRef>,
        hop: Option<HopTrace>,
    ) -> CycleOutput {
        let mut s = JointState {
            count: self.core.config().joints() as u64,
            servo_ok_mask: self.ok_mask,
            gripper_closed: u64::from(self.gripper_closed),
            gripper_configured: u64::from(self.gripper.is_some()),
            ..Default::default()
        };
        if self.gripper.is_some() {
            let g = &self.gripper_reading;
            s.gripper_ok = u64::from(g.ok);
            s.gripper_position_rad = g.position_rad;
            s.gripper_current_ma = g.current_ma;
            s.gripper_holding = u64::from(g.ok && self.hold_run >= HOLD_CYCLES);
        }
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

    fn bus_failed(&mut self, what: String, e: &uam_servo_bus::Error, now_ns: u64) {
        self.bus_errors += 1;
        tracing::debug!("bus {what}");
        if e.is_device_error() && self.device_lost_since_ns.is_none() {
            tracing::warn!("arm bus device lost ({what}): reopening");
            self.device_lost_since_ns = Some(now_ns);
        }
        self.last_error = Some(what);
    }

    /// A summary of what [`health`](Self::health) reports that changes
    /// when its state or flags do (reference status, live servos, device,
    /// bus errors, shut-down and re-powered servos), without building the
    /// health: cheap and allocation-free, for a loop that publishes the
    /// health at once when this changes and otherwise at its own rate.
    pub fn health_key(&self) -> (RefStatus, u64, bool, bool, u64, u64, bool) {
        let shut = self.shutdown_mask();
        (
            self.status,
            self.ok_mask,
            self.device_lost_since_ns.is_some(),
            self.last_error.is_some(),
            shut,
            self.repowered_mask,
            self.gripper_missing(),
        )
    }

    /// A gripper servo is configured and did not answer in the last cycle.
    fn gripper_missing(&self) -> bool {
        self.gripper.is_some() && !self.gripper_reading.ok
    }

    /// Joints whose servo shut down on a hardware error.
    fn shutdown_mask(&self) -> u64 {
        self.shutdown_errors
            .iter()
            .enumerate()
            .filter(|(_, e)| **e != 0)
            .fold(0u64, |m, (i, _)| m | (1 << i))
    }

    /// Health after the last cycle.
    pub fn health(&self) -> DriverHealth {
        let bus = self.bus.stats();
        let core = self.core.counters();
        let n = self.core.config().joints();
        let all = if n >= 64 { u64::MAX } else { (1u64 << n) - 1 };
        let c = counters::ArmDriver {
            bus_cycles: self.cycles,
            crc_errors: bus.crc_errors + bus.malformed + bus.status_errors,
            timeouts: bus.timeouts,
            retries: bus.retries,
            silent_mask: silent_mask(&bus),
            rejected_refs: core.rejected_non_finite + core.rejected_count,
            stale_steps: core.stale_steps,
            bus_errors: self.bus_errors + bus.adapter_errors,
        };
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
        let ids_of = |m: u64| -> Vec<u8> {
            bus.servos
                .iter()
                .enumerate()
                .filter(|(i, _)| m & (1 << i) != 0)
                .map(|(_, s)| s.servo_id)
                .collect()
        };
        if self.device_lost_since_ns.is_some() {
            flags |= flag::DEVICE_LOST;
            parts.insert(0, "device lost: reopening".into());
        }
        let shut = self.shutdown_mask();
        if shut != 0 {
            flags |= flag::SHUTDOWN;
            let errs: Vec<String> = self
                .shutdown_errors
                .iter()
                .filter(|e| **e != 0)
                .map(|e| format!("{e:#04x}"))
                .collect();
            parts.insert(
                0,
                format!("hw error: ids {:?} {}", ids_of(shut), errs.join(",")),
            );
        }
        let alert = bus
            .servos
            .iter()
            .enumerate()
            .filter(|(_, s)| s.hardware_alert)
            .fold(0u64, |m, (i, _)| m | (1 << i));
        if alert != 0 {
            flags |= flag::HARDWARE_ALERT;
            if shut == 0 {
                parts.push(format!("hw alert: ids {:?}", ids_of(alert)));
            }
        }
        if self.repowered_mask != 0 {
            flags |= flag::REPOWERED;
            parts.push(format!(
                "re-enabled: ids {:?} x{}",
                ids_of(self.repowered_mask),
                self.repowers
            ));
        }
        if let Some(e) = &self.last_error {
            flags |= flag::BUS_ERROR;
            parts.push(e.clone());
        }
        if self.gripper_missing() {
            flags |= flag::GRIPPER_MISSING;
            let id = self.gripper.map_or(0, |g| g.servo_id);
            parts.push(format!("gripper: no answer (id {id})"));
        }
        let degraded = flags
            & (flag::STALE
                | flag::SERVO_MISSING
                | flag::BUS_ERROR
                | flag::HARDWARE_ALERT
                | flag::DEVICE_LOST
                | flag::SHUTDOWN
                | flag::GRIPPER_MISSING)
            != 0;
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

    /// Releases the servos (torque off / exit MIT mode). Only for a stop
    /// that [`crate::stop::on_stop`] allows to release.
    pub fn release(&mut self) -> Result<(), DriverError> {
        self.bus.stop().map_err(DriverError::Bus)
    }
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
