//! The driver binary against emulated servos in the test process: IPC
//! ports of a private stack, the child process, and the checks every bus
//! shares.

#![allow(dead_code)]

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use uam_msgs::{
    AutopilotState, GripperCmd, Health, HopTrace, JointState, JointVelocityRef, LandedState,
    NodeId, ServiceState, counters, topics,
};
use uam_runtime::{Ipc, Publisher, Subscriber, mono_ns, trace};
use uam_servo_emu::{EmulatedAkMotors, EmulatedDynamixelBus, Faults};
use uam_test_support::ChildGuard;

/// Rate bounds of the paper airframe.
pub const RATE_MAX: [f64; 4] = [0.0, 0.45, 0.3, 0.15];
/// Joint limits of the paper airframe.
pub const Q_MAX: [f64; 4] = [0.0, 1.25, 1.0, 0.5];

/// The driver process, killed when dropped (also when a test fails).
pub struct DriverProcess(pub ChildGuard);

impl DriverProcess {
    /// Starts the driver binary in stack `prefix` with `--set` overrides.
    pub fn spawn(prefix: &str, sets: &[String]) -> Self {
        Self::start(prefix, sets, &[], Stdio::inherit())
    }

    /// Starts the driver with extra command-line arguments; its stderr is
    /// piped (read it with [`DriverProcess::wait_output`]).
    pub fn spawn_with(prefix: &str, sets: &[String], args: &[&str]) -> Self {
        Self::start(prefix, sets, args, Stdio::piped())
    }

    /// The driver binary outside systemd and the launcher, its stderr to `stderr`.
    fn start(prefix: &str, sets: &[String], args: &[&str], stderr: Stdio) -> Self {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_uam-arm-driver"));
        cmd.args(["--ipc-prefix", prefix])
            .args(args)
            .env_remove("NOTIFY_SOCKET")
            .env_remove("WATCHDOG_USEC")
            .env_remove("UAM_AIRFRAME")
            .env_remove("UAM_CLOCK")
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(stderr);
        for s in sets {
            cmd.args(["--set", s]);
        }
        DriverProcess(ChildGuard::spawn(&mut cmd).expect("spawn uam-arm-driver"))
    }

    /// Waits up to `timeout` for the process to exit by itself; its status
    /// and (when piped) its stderr.
    pub fn wait_output(&mut self, timeout: Duration) -> Option<(std::process::ExitStatus, String)> {
        let out = self.0.wait_output(timeout).ok()??;
        Some((
            out.status,
            String::from_utf8_lossy(&out.stderr).into_owned(),
        ))
    }

    /// Sends SIGTERM and waits up to `timeout` for the exit status.
    pub fn terminate(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        self.0.terminate(timeout)
    }
}

/// The emulated servos, whichever bus.
pub trait Emu {
    /// Device the driver opens.
    fn device(&self) -> String;
    /// Servo angles, rad.
    fn positions(&self) -> Vec<f64>;
    /// Injects faults into one servo.
    fn fault(&self, id: u8, f: Faults);
    /// True per servo while it is powered (torque on / MIT mode).
    fn powered(&self) -> Vec<bool>;
}

impl Emu for EmulatedDynamixelBus {
    fn device(&self) -> String {
        self.device_path().to_string()
    }
    fn positions(&self) -> Vec<f64> {
        EmulatedDynamixelBus::positions(self)
    }
    fn fault(&self, id: u8, f: Faults) {
        self.set_fault(id, f)
    }
    fn powered(&self) -> Vec<bool> {
        self.torque_enabled()
    }
}

impl Emu for EmulatedAkMotors {
    fn device(&self) -> String {
        self.device_path().to_string()
    }
    fn positions(&self) -> Vec<f64> {
        EmulatedAkMotors::positions(self)
    }
    fn fault(&self, id: u8, f: Faults) {
        self.set_fault(id, f)
    }
    fn powered(&self) -> Vec<bool> {
        self.motor_mode()
    }
}

/// The test's side of the stack.
pub struct Stack {
    _ipc: Ipc,
    /// plan/joint_velocity.
    pub refs: Publisher<JointVelocityRef>,
    /// plan/gripper.
    pub gripper: Publisher<GripperCmd>,
    /// arm/joint_state.
    pub joints: Subscriber<JointState>,
    /// trace/hops.
    pub hops: Subscriber<HopTrace>,
    /// health/arm-driver.
    pub health: Subscriber<Health>,
    /// autopilot/state (the test plays the MAVLink bridge).
    pub autopilot: Publisher<AutopilotState>,
    /// Everything received so far.
    pub states: Vec<JointState>,
    /// Hop traces received so far.
    pub traces: Vec<HopTrace>,
    /// Health received so far.
    pub healths: Vec<Health>,
    /// (seq, trace id, mono publish time) of every reference sent.
    pub sent: Vec<(u64, u64, u64)>,
}

impl Stack {
    /// Ports in stack `prefix` (create before the driver starts).
    pub fn new(prefix: &str) -> Self {
        let ipc = Ipc::new("arm-driver-test", prefix).unwrap();
        Stack {
            refs: ipc.publisher(&topics::PLAN_JOINT_VELOCITY).unwrap(),
            gripper: ipc.publisher(&topics::PLAN_GRIPPER).unwrap(),
            joints: ipc.subscriber(&topics::ARM_JOINT_STATE).unwrap(),
            hops: ipc.subscriber(&topics::TRACE_HOPS).unwrap(),
            health: ipc.subscriber(&topics::health("arm-driver")).unwrap(),
            autopilot: ipc.publisher(&topics::AUTOPILOT_STATE).unwrap(),
            _ipc: ipc,
            states: Vec::new(),
            traces: Vec::new(),
            healths: Vec::new(),
            sent: Vec::new(),
        }
    }

    /// Takes everything pending.
    pub fn drain(&mut self) {
        while let Some(r) = self.joints.receive() {
            self.states.push(r.msg);
        }
        while let Some(r) = self.hops.receive() {
            self.traces.push(r.msg);
        }
        while let Some(r) = self.health.receive() {
            self.healths.push(r.msg);
        }
    }

    /// Waits for the first joint state (the driver is up).
    pub fn wait_first_state(&mut self, timeout: Duration) -> JointState {
        let start = Instant::now();
        while start.elapsed() < timeout {
            self.drain();
            if let Some(s) = self.states.last() {
                return *s;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        panic!("no arm/joint_state within {timeout:?}");
    }

    /// Publishes one reference stamped now (monotonic), with a planner trace.
    pub fn send_ref(&mut self, qdot: [f64; 4]) {
        let now = mono_ns();
        let trace_id = 1000 + self.sent.len() as u64;
        let mut r = JointVelocityRef {
            count: 4,
            ..Default::default()
        };
        r.qdot_radps[..4].copy_from_slice(&qdot);
        r.header.stamp_ns = now;
        r.header.trace = trace::start(trace_id, NodeId::Planner, now, now);
        let seq = self.refs.publish(r).unwrap();
        self.sent.push((seq, trace_id, now));
    }

    /// Publishes `qdot` at `hz` for `secs`, collecting outputs meanwhile.
    /// Returns the mono times of the first and last reference.
    pub fn stream(&mut self, qdot: [f64; 4], hz: f64, secs: f64) -> (u64, u64) {
        let period = Duration::from_secs_f64(1.0 / hz);
        let start = Instant::now();
        let first = mono_ns();
        let mut last = first;
        let mut next = start;
        while start.elapsed().as_secs_f64() < secs {
            self.send_ref(qdot);
            last = self.sent.last().map_or(last, |s| s.2);
            next += period;
            self.drain();
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
        }
        (first, last)
    }

    /// Collects outputs for `secs` without sending.
    pub fn idle(&mut self, secs: f64) {
        let start = Instant::now();
        while start.elapsed().as_secs_f64() < secs {
            self.drain();
            std::thread::sleep(Duration::from_millis(2));
        }
        self.drain();
    }

    /// Publishes an autopilot state stamped now, armed or not, with a
    /// heartbeat received now and PX4 saying in the air when armed, on the
    /// ground when not.
    pub fn send_autopilot(&mut self, armed: bool) {
        let landed = if armed {
            LandedState::InAir
        } else {
            LandedState::OnGround
        };
        self.send_autopilot_with(armed, 0, landed);
    }

    /// Publishes an autopilot state whose telemetry stamp is now, its
    /// heartbeat (armed or not) received `heartbeat_age_ns` ago and its
    /// landed state `landed` received now.
    pub fn send_autopilot_with(&mut self, armed: bool, heartbeat_age_ns: u64, landed: LandedState) {
        let now = mono_ns();
        let mut a = AutopilotState {
            armed: u64::from(armed),
            heartbeat_ok: 1,
            attitude_valid: 1,
            heartbeat_rx_ns: now - heartbeat_age_ns,
            landed_state: landed as u64,
            landed_rx_ns: now,
            ..Default::default()
        };
        a.header.stamp_ns = now;
        self.autopilot.publish(a).unwrap();
    }

    /// The newest health.
    pub fn last_health(&self) -> Health {
        *self.healths.last().expect("health received")
    }
}

/// The sets that point the paper airframe at an emulated bus.
pub fn sets(kind: &str, device: &str) -> Vec<String> {
    vec![
        format!("arm.bus.kind={kind}"),
        format!("arm.bus.device={device}"),
        // A loaded test machine: give replies time, but keep the cycle.
        "arm.bus.timeout_ms=5.0".into(),
    ]
}

/// Every joint state's goals moved no faster than the rate bounds allow
/// over the time between the stamps, and stayed within the joint limits.
/// A joint state carries the goals of the last write, which a reference
/// may have made up to one bus period (10 ms, plus the cycle's jitter)
/// before the state's stamp: the goals of two states span at most their
/// stamps' difference plus [`WRITE_SLACK_S`]. Over ten states the same
/// slack is a small part of the span.
pub fn check_rate_and_limits(states: &[JointState]) {
    let check = |a: &JointState, b: &JointState, cap: f64| {
        let dt = b.header.stamp_ns.saturating_sub(a.header.stamp_ns) as f64 * 1e-9;
        let dt = (dt + WRITE_SLACK_S).min(cap);
        for (i, rate) in RATE_MAX.iter().enumerate() {
            let dg = (b.goal_rad[i] - a.goal_rad[i]).abs();
            assert!(
                dg <= rate * dt + 1e-9,
                "joint {i}: goal moved {dg} in {dt} s"
            );
        }
    };
    for w in states.windows(2) {
        check(&w[0], &w[1], 0.05 + WRITE_SLACK_S);
        for (g, q) in w[1].goal_rad.iter().zip(Q_MAX) {
            assert!(*g <= q + 1e-12 && *g >= -q - 1e-12);
        }
    }
    for w in states.windows(11) {
        check(&w[0], &w[10], f64::INFINITY);
    }
}

/// See [`check_rate_and_limits`].
pub const WRITE_SLACK_S: f64 = 0.015;

/// The full scenario: follow the integrated references (clamped to rate
/// bounds and limits), hold on stale references, hop traces after the
/// writes; SIGTERM while armed holds every servo powered where it is.
pub fn follow_hold_trace(emu: &dyn Emu, kind: &str, prefix: &str, pos_tol: f64) {
    let mut stack = Stack::new(prefix);
    let mut driver = DriverProcess::spawn(prefix, &sets(kind, &emu.device()));
    let first = stack.wait_first_state(Duration::from_secs(30));
    assert_eq!(first.count, 4);
    assert_eq!(first.servo_ok_mask, 0b1111, "all servos answer");
    let q0 = first.q_rad;
    // Let the goals be seeded and the stream settle.
    stack.idle(0.2);
    let n0 = stack.states.len();
    // Rates beyond the bounds: q1 is locked, q2 clamps to 0.45.
    let qdot = [0.3, 0.6, -0.2, 0.15];
    let (t_first, t_last) = stack.stream(qdot, 100.0, 1.0);
    stack.idle(0.7);
    let states = stack.states[n0..].to_vec();
    assert!(states.len() > 100, "{} joint states", states.len());
    check_rate_and_limits(&states);

    // Integration runs from the first reference until the last one goes stale.
    let span = (t_last - t_first) as f64 * 1e-9 + 0.1;
    let last = *states.last().unwrap();
    let expect = [
        0.0,
        q0[1] + 0.45 * span,
        q0[2] - 0.2 * span,
        (q0[3] + 0.15 * span).min(0.5),
    ];
    for (i, e) in expect.iter().enumerate() {
        assert!(
            (last.goal_rad[i] - e).abs() < 0.05,
            "joint {i}: goal {} expected {}",
            last.goal_rad[i],
            e
        );
        assert!(
            (last.q_rad[i] - last.goal_rad[i]).abs() < pos_tol,
            "joint {i}: measured {} goal {}",
            last.q_rad[i],
            last.goal_rad[i]
        );
    }
    assert_eq!(last.goal_rad[0], 0.0);
    // At its limit, kept inside by up to half a bus step (so that the goal
    // rounded on the wire never passes it).
    assert!(
        (0.5 - 1e-3..=0.5).contains(&last.goal_rad[3]),
        "q4 at its limit: {}",
        last.goal_rad[3]
    );
    for (p, g) in emu.positions().iter().zip(&last.goal_rad) {
        assert!((p - g).abs() < pos_tol);
    }

    // Stale: after the last reference's timeout the goals hold exactly.
    let held: Vec<&JointState> = states
        .iter()
        .filter(|s| s.header.stamp_ns > t_last + 150_000_000)
        .collect();
    assert!(held.len() > 30, "{} held states", held.len());
    assert!(held.iter().all(|s| s.goal_rad == last.goal_rad));
    let h = stack.last_health();
    assert_eq!(h.state, ServiceState::Degraded as u64);
    assert!(
        h.detail.as_str().contains("stale refs: holding"),
        "{}",
        h.detail.as_str()
    );
    let c = counters::ArmDriver::from_slots(h.counters);
    assert!(c.stale_steps > 30, "stale steps {}", c.stale_steps);
    assert!(c.bus_cycles as usize >= states.len());

    // Hop traces: the reference's trace plus the driver's hop, after the write.
    let hops = stack.traces.clone();
    assert!(
        hops.len() * 3 >= stack.sent.len(),
        "{} hops for {} refs",
        hops.len(),
        stack.sent.len()
    );
    for h in &hops {
        let &(_, trace_id, sent_ns) = stack
            .sent
            .iter()
            .find(|s| s.0 == h.ref_seq)
            .expect("hop of a sent reference");
        assert_eq!(h.sink, NodeId::ArmDriver as u64);
        let t = &h.header.trace;
        assert_eq!(t.trace_id, trace_id);
        let hs = t.hops();
        assert_eq!(hs.len(), 2);
        assert_eq!(hs[0].node_id, NodeId::Planner as u64);
        assert_eq!(hs[1].node_id, NodeId::ArmDriver as u64);
        assert!(hs[1].recv_ns >= sent_ns);
        assert!(hs[1].send_ns >= hs[1].recv_ns);
        assert_eq!(hs[1].send_ns, h.wire_ns);
        assert!(h.wire_ns - sent_ns < 1_000_000_000);
    }
    // Joint states caused by a reference carry its trace.
    assert!(states.iter().any(|s| {
        let hs = s.header.trace.hops();
        hs.len() == 2 && hs[0].node_id == NodeId::Planner as u64
    }));

    // SIGTERM while armed: exit 0, every servo still powered, holding.
    stack.send_autopilot(true);
    std::thread::sleep(Duration::from_millis(50));
    assert!(emu.powered().iter().all(|&p| p));
    let status = driver.terminate(Duration::from_secs(10)).expect("exited");
    assert!(status.success(), "{status:?}");
    let before = emu.positions();
    std::thread::sleep(Duration::from_millis(300));
    assert!(emu.powered().iter().all(|&p| p), "{:?}", emu.powered());
    for (a, b) in before.iter().zip(emu.positions()) {
        assert!((a - b).abs() < pos_tol, "moved after the stop: {a} -> {b}");
    }
}

/// What the autopilot said before the stop of [`stop_releases_only_when_disarmed`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BeforeStop {
    /// Nothing: no autopilot state at all.
    Silent,
    /// Disarmed by a heartbeat just received, and PX4 on the ground.
    OnGround,
    /// The forged disarm: a heartbeat just received says disarmed and the
    /// telemetry stamp is fresh, but PX4's landed state says in the air.
    DisarmedInAir,
    /// Disarmed and on the ground, the telemetry stamp fresh, but the
    /// heartbeat that said disarmed was received 2 s ago.
    StaleHeartbeat,
}

/// A stop releases the servos only on [`BeforeStop::OnGround`]; in every
/// other case every servo stays powered and the journal says why.
pub fn stop_releases_only_when_disarmed(
    emu: &dyn Emu,
    kind: &str,
    prefix: &str,
    before: BeforeStop,
) {
    let mut stack = Stack::new(prefix);
    let mut driver = DriverProcess::spawn_with(prefix, &sets(kind, &emu.device()), &[]);
    stack.wait_first_state(Duration::from_secs(30));
    stack.idle(0.2);
    assert!(emu.powered().iter().all(|&p| p));
    for _ in 0..10 {
        match before {
            BeforeStop::Silent => {}
            BeforeStop::OnGround => stack.send_autopilot_with(false, 0, LandedState::OnGround),
            BeforeStop::DisarmedInAir => stack.send_autopilot_with(false, 0, LandedState::InAir),
            BeforeStop::StaleHeartbeat => {
                stack.send_autopilot_with(false, 2_000_000_000, LandedState::OnGround)
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = driver.terminate(Duration::from_secs(10)).expect("exited");
    assert!(status.success(), "{status:?}");
    let (_, log) = driver.wait_output(Duration::from_secs(1)).expect("output");
    std::thread::sleep(Duration::from_millis(100));
    let why = match before {
        BeforeStop::OnGround => {
            assert!(emu.powered().iter().all(|&p| !p), "{:?}", emu.powered());
            return;
        }
        BeforeStop::Silent => "no autopilot heartbeat received",
        BeforeStop::DisarmedInAir => "PX4's landed state is in air",
        BeforeStop::StaleHeartbeat => "the last autopilot heartbeat is older than 1.5 s",
    };
    assert!(emu.powered().iter().all(|&p| p), "{:?}", emu.powered());
    assert!(
        log.contains(&format!("holding position, torque on: {why}")),
        "{log}"
    );
}

/// A silent servo and corrupted answers: reported, the others keep going.
pub fn faults_reported(emu: &dyn Emu, kind: &str, prefix: &str, crc_expected: bool) {
    let mut stack = Stack::new(prefix);
    let _driver = DriverProcess::spawn(prefix, &sets(kind, &emu.device()));
    stack.wait_first_state(Duration::from_secs(30));
    stack.idle(0.1);
    emu.fault(3, Faults::silent());
    emu.fault(2, Faults::corrupt_every(4));
    emu.fault(4, Faults::garbage_every(5, 7));
    let mut g = GripperCmd {
        close: 1,
        ..Default::default()
    };
    g.header.stamp_ns = mono_ns();
    stack.gripper.publish(g).unwrap();
    let n0 = stack.states.len();
    let stuck = emu.positions()[2];
    stack.stream([0.0, 0.3, 0.3, 0.15], 100.0, 1.0);
    stack.idle(0.3);
    let states = stack.states[n0..].to_vec();
    let tail = &states[states.len() - 40..];
    assert!(tail.iter().all(|s| s.servo_ok_mask & 0b0100 == 0));
    let ok = |bit: u64| tail.iter().filter(|s| s.servo_ok_mask & bit != 0).count();
    assert!(ok(0b0001) >= 38, "servo 1 answered {}/40", ok(0b0001));
    assert!(ok(0b0010) >= 30, "servo 2 answered {}/40", ok(0b0010));
    assert!(ok(0b1000) >= 30, "servo 4 answered {}/40", ok(0b1000));
    assert_eq!(tail.last().unwrap().gripper_closed, 1);
    // The others followed their goals; the silent one did not move.
    let last = tail.last().unwrap();
    assert!(last.goal_rad[1] > 0.25 && last.goal_rad[3] > 0.12);
    let pos = emu.positions();
    assert!((pos[1] - last.goal_rad[1]).abs() < 0.02, "{pos:?}");
    assert!((pos[3] - last.goal_rad[3]).abs() < 0.02, "{pos:?}");
    // Its goal moved by 0.3 rad; the servo only settles within a tick.
    assert!(last.goal_rad[2] - stuck > 0.25);
    assert!((pos[2] - stuck).abs() < 0.005, "{pos:?} vs {stuck}");
    stack.idle(0.2);
    let h = stack.last_health();
    assert_eq!(h.state, ServiceState::Degraded as u64);
    let c = counters::ArmDriver::from_slots(h.counters);
    assert_eq!(c.silent_mask, 0b0100, "silent mask");
    assert!(c.timeouts >= 3, "timeouts {}", c.timeouts);
    assert!(c.retries > 0, "retries {}", c.retries);
    if crc_expected {
        assert!(c.crc_errors > 0, "crc/malformed {}", c.crc_errors);
    }
    assert!(
        h.detail.as_str().contains("no answer: ids [3]"),
        "{}",
        h.detail.as_str()
    );
}
