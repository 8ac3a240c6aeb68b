//! The real bridge binary against the emulated autopilot over loopback UDP,
//! with a reference generator in a child process: engagement and arming,
//! the sign of every axis and of yaw, `autopilot/state` in ENU/FLU,
//! `trace/hops`, hover after the reference publisher dies, hold after the
//! bridge stops, a flood of garbage datagrams; and the bridge on a sim clock
//! shared with the autopilot, as in SITL.

mod common;

use std::net::UdpSocket;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use common::*;
use rand::{Rng, SeedableRng};
use uam_mavlink_link::{LinkConfig, Px4Mode, VelocitySetpoint};
use uam_msgs::{
    AutopilotState, BodyVelocityRef, FlightMode, Header, Health, HopTrace, NodeId, ServiceState,
    SimClock, counters, topics,
};
use uam_px4_emu::{EmulatedAutopilot, EmulatorConfig, PlantState};
use uam_runtime::{Ipc, Publisher, Subscriber, mono_ns, trace};

const BRIDGE: &str = env!("CARGO_BIN_EXE_uam-mavlink-bridge");
const ENTRY: &str = "child_entry";
const LONG: Duration = Duration::from_secs(15);

#[test]
fn child_entry() {
    if std::env::var("UAM_TEST_CHILD").as_deref() == Ok("refgen") {
        refgen_main();
    }
}

/// The test's side of the stack: the vehicle, the bridge, the reference
/// generator, and the topics the bridge publishes.
struct Rig {
    prefix: String,
    vehicle: Vehicle,
    bridge: ChildGuard,
    refgen: Option<ChildGuard>,
    cmd: Publisher<BodyVelocityRef>,
    velocity: VelocitySetpoint,
    state_sub: Subscriber<AutopilotState>,
    hops_sub: Subscriber<HopTrace>,
    health_sub: Subscriber<Health>,
    state: Option<AutopilotState>,
    hops: Vec<HopTrace>,
    health: Option<Health>,
    _ipc: Ipc,
}

impl Rig {
    fn new(name: &str, initial: PlantState) -> Self {
        let prefix = unique_prefix(name);
        let ipc = Ipc::new("test-parent", &prefix).unwrap();
        let vehicle = Vehicle::start(initial);
        let bridge = spawn_bridge(BRIDGE, &prefix, vehicle.port(), &[]);
        Self {
            cmd: ipc.publisher(&command_topic()).unwrap(),
            state_sub: ipc.subscriber(&topics::AUTOPILOT_STATE).unwrap(),
            hops_sub: ipc.subscriber(&topics::TRACE_HOPS).unwrap(),
            health_sub: ipc.subscriber(&topics::health("mavlink-bridge")).unwrap(),
            _ipc: ipc,
            prefix,
            vehicle,
            bridge,
            refgen: None,
            velocity: VelocitySetpoint::ZERO,
            state: None,
            hops: Vec::new(),
            health: None,
        }
    }

    fn start_refgen(&mut self) {
        self.refgen = Some(spawn_child(ENTRY, "refgen", &self.prefix, &[]));
    }

    /// Tells the generator the velocity and takes what the bridge published.
    fn pump(&mut self) {
        let m = BodyVelocityRef {
            velocity_w_mps: self.velocity.velocity_enu_mps,
            yaw_rate_radps: self.velocity.yaw_rate_radps,
            ..Default::default()
        };
        self.cmd.publish(m).unwrap();
        while let Some(r) = self.state_sub.receive() {
            self.state = Some(r.msg);
        }
        while let Some(r) = self.hops_sub.receive() {
            self.hops.push(r.msg);
        }
        while let Some(r) = self.health_sub.receive() {
            self.health = Some(r.msg);
        }
    }

    /// Pumps every 2 ms until `f` holds (true) or `timeout` passes (false).
    fn until(&mut self, timeout: Duration, mut f: impl FnMut(&mut Self) -> bool) -> bool {
        let start = Instant::now();
        loop {
            self.pump();
            if f(self) {
                return true;
            }
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn run_for(&mut self, d: Duration) {
        self.until(d, |_| false);
    }

    fn set(&mut self, v: [f64; 3], yaw_rate: f64) {
        self.velocity = VelocitySetpoint {
            velocity_enu_mps: v,
            yaw_rate_radps: yaw_rate,
        };
    }

    /// Waits until the autopilot follows the current velocity.
    fn wait_followed(&mut self) {
        let want = self.velocity;
        let ok = self.until(Duration::from_secs(2), |r| {
            close_sp(&r.vehicle.handle.command().setpoint, &want, 1e-6)
        });
        assert!(
            ok,
            "autopilot setpoint {:?}, wanted {want:?}",
            self.vehicle.handle.command()
        );
    }

    fn engaged(&self) -> bool {
        let c = self.vehicle.handle.command();
        c.mode == Px4Mode::Offboard && c.armed
    }

    fn health_port(&self) -> u16 {
        let h = self.health.as_ref().expect("health");
        let d = h.detail.as_str();
        d.split("port=")
            .nth(1)
            .and_then(|p| p.split_whitespace().next())
            .and_then(|p| p.parse().ok())
            .unwrap_or_else(|| panic!("no port in health detail {d:?}"))
    }

    /// Starts the generator and, as the pilot, arms and switches to
    /// OFFBOARD (every 200 ms until PX4 takes it); waits until engaged.
    fn engage(&mut self) {
        self.start_refgen();
        let mut n = 0u32;
        let ok = self.until(LONG, |r| {
            n += 1;
            if n.is_multiple_of(100) {
                r.vehicle.pilot_engage();
            }
            r.engaged()
        });
        assert!(ok, "not engaged: {:?}", self.vehicle.handle.status());
        let ok = self.until(Duration::from_secs(2), |r| {
            r.health
                .is_some_and(|h| h.state == ServiceState::Ok as u64 && h.flags & 0xff == 4)
        });
        assert!(ok, "health not ok/engaged: {:?}", self.health);
        assert!(self.health.unwrap().detail.as_str().starts_with("engaged"));
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn close_sp(a: &VelocitySetpoint, b: &VelocitySetpoint, tol: f64) -> bool {
    (0..3).all(|i| close(a.velocity_enu_mps[i], b.velocity_enu_mps[i], tol))
        && close(a.yaw_rate_radps, b.yaw_rate_radps, tol)
}

fn initial_plant() -> PlantState {
    PlantState {
        position_enu_m: [1.0, 2.0, 3.0],
        velocity_enu_mps: [0.0; 3],
        rpy_rad: [0.05, -0.03, 0.5],
        body_rates_flu_radps: [0.0; 3],
    }
}

#[test]
fn bridge_flies_the_emulated_vehicle_and_fails_safe() {
    let mut rig = Rig::new("fly", initial_plant());
    assert!(
        rig.until(LONG, |r| r.health.is_some()),
        "no health from the bridge"
    );
    // Disarmed, PX4's landed state says on the ground.
    let on_ground = uam_msgs::LandedState::OnGround as u64;
    assert!(
        rig.until(LONG, |r| r
            .state
            .is_some_and(|s| s.armed == 0 && s.landed_state == on_ground)),
        "{:?}",
        rig.state
    );
    rig.engage();

    // Each axis and yaw, both signs: the autopilot gets the velocity and the
    // plant moves that way, and only that way.
    let phases: [([f64; 3], f64); 8] = [
        ([0.3, 0.0, 0.0], 0.0),
        ([-0.3, 0.0, 0.0], 0.0),
        ([0.0, 0.3, 0.0], 0.0),
        ([0.0, -0.3, 0.0], 0.0),
        ([0.0, 0.0, 0.15], 0.0),
        ([0.0, 0.0, -0.15], 0.0),
        ([0.0, 0.0, 0.0], 0.3),
        ([0.0, 0.0, 0.0], -0.3),
    ];
    for (v, r) in phases {
        rig.set(v, r);
        rig.wait_followed();
        let p0 = rig.vehicle.state();
        let t0 = Instant::now();
        rig.run_for(Duration::from_millis(400));
        let p1 = rig.vehicle.state();
        let dt = t0.elapsed().as_secs_f64();
        for i in 0..3 {
            let d = p1.position_enu_m[i] - p0.position_enu_m[i];
            if v[i] == 0.0 {
                assert!(d.abs() < 0.01, "axis {i} moved {d} for {v:?}");
            } else {
                assert!(d * v[i] > 0.0, "axis {i} moved {d} for {v:?}");
                assert!(close(d, v[i] * dt, 0.5 * v[i].abs() * dt), "{d} {v:?}");
            }
        }
        let dyaw = p1.rpy_rad[2] - p0.rpy_rad[2];
        if r == 0.0 {
            assert!(dyaw.abs() < 0.01, "yaw moved {dyaw}");
        } else {
            assert!(dyaw * r > 0.0, "yaw moved {dyaw} for rate {r}");
        }
    }

    // autopilot/state: ENU/FLU values of the plant, mode and flags.
    rig.set([0.2, -0.1, 0.05], 0.25);
    rig.wait_followed();
    rig.run_for(Duration::from_millis(300));
    let s = rig.state.expect("autopilot/state");
    let p = rig.vehicle.state();
    for i in 0..3 {
        assert!(
            close(s.velocity_w_mps[i], p.velocity_enu_mps[i], 1e-5),
            "{s:?}"
        );
        assert!(
            close(s.position_w_m[i], p.position_enu_m[i], 0.03),
            "{s:?} {p:?}"
        );
    }
    assert!(close(s.rpy_rad[0], 0.05, 1e-5) && close(s.rpy_rad[1], -0.03, 1e-5));
    assert!(close(s.rpy_rad[2], p.rpy_rad[2], 0.03), "{s:?} {p:?}");
    assert!(close(s.angular_velocity_b_radps[2], 0.25, 1e-5), "{s:?}");
    assert_eq!(s.mode, FlightMode::Offboard as u64);
    assert_eq!(s.custom_mode, u64::from(Px4Mode::Offboard.to_custom_mode()));
    assert_eq!(
        (s.armed, s.heartbeat_ok, s.position_valid, s.attitude_valid),
        (1, 1, 1, 1)
    );
    let age = uam_runtime::mono_ns().saturating_sub(s.header.stamp_ns);
    assert!(age < 500_000_000, "stamp {} ms old", age / 1_000_000);
    // PX4's landed state, asked for at 5 Hz, with its own receive time; the
    // heartbeat's receive time is its own (1 Hz), not the telemetry's (50 Hz).
    assert_eq!(s.landed_state, uam_msgs::LandedState::InAir as u64, "{s:?}");
    let now = uam_runtime::mono_ns();
    assert!(now.saturating_sub(s.landed_rx_ns) < 500_000_000, "{s:?}");
    assert!(
        now.saturating_sub(s.heartbeat_rx_ns) < 1_500_000_000,
        "{s:?}"
    );
    let apart = rig.until(Duration::from_secs(3), |r| {
        r.state
            .is_some_and(|s| s.header.stamp_ns > s.heartbeat_rx_ns + 100_000_000)
    });
    assert!(
        apart,
        "heartbeat time follows the telemetry: {:?}",
        rig.state
    );
    rig.set([0.0; 3], 0.0);
    rig.wait_followed();
    rig.run_for(Duration::from_millis(200));
    let (s, p) = (rig.state.unwrap(), rig.vehicle.state());
    for i in 0..3 {
        assert!(
            close(s.position_w_m[i], p.position_enu_m[i], 1e-4),
            "{s:?} {p:?}"
        );
    }
    assert!(close(s.rpy_rad[2], p.rpy_rad[2], 1e-4), "{s:?} {p:?}");

    // trace/hops: the generator's trace plus the bridge's hop, once per reference.
    assert!(rig.hops.len() > 200, "{} hop traces", rig.hops.len());
    let mut last_seq = None;
    for h in &rig.hops {
        assert_eq!(h.sink, NodeId::MavlinkBridge as u64);
        let hops = h.header.trace.hops();
        assert_eq!(hops.len(), 2, "{hops:?}");
        assert_eq!(hops[0].node_id, NodeId::Planner as u64);
        assert_eq!(hops[1].node_id, NodeId::MavlinkBridge as u64);
        assert_eq!(
            h.header.trace.trace_id, h.ref_seq,
            "the generator's id is its seq"
        );
        assert!(hops[0].send_ns <= hops[1].recv_ns && hops[1].recv_ns <= hops[1].send_ns);
        assert_eq!(h.wire_ns, hops[1].send_ns);
        assert!(
            last_seq.is_none_or(|s| h.ref_seq > s),
            "ref_seq not increasing"
        );
        last_seq = Some(h.ref_seq);
    }

    // The reference publisher dies: zero velocity within 150 ms, still OFFBOARD.
    rig.set([0.3, 0.0, 0.0], 0.0);
    rig.wait_followed();
    drop(rig.refgen.take());
    let killed = Instant::now();
    let zero = wait_for(Duration::from_secs(1), || {
        let c = rig.vehicle.handle.command();
        (c.setpoint == VelocitySetpoint::ZERO).then(|| killed.elapsed())
    })
    .expect("setpoint never became zero");
    assert!(zero <= Duration::from_millis(150), "zero after {zero:?}");
    assert!(rig.engaged(), "{:?}", rig.vehicle.handle.command());

    // A new publisher is followed again.
    rig.start_refgen();
    rig.set([0.0, 0.2, 0.0], 0.0);
    rig.wait_followed();
    assert!(rig.engaged());

    // The bridge stops (SIGTERM, exit 0): the autopilot holds after 1 s.
    let stopped = Instant::now();
    let status = rig
        .bridge
        .terminate(Duration::from_secs(5))
        .expect("bridge exit");
    assert!(status.success(), "bridge exit {status:?}");
    let held = wait_for(Duration::from_secs(3), || {
        (rig.vehicle.handle.command().mode != Px4Mode::Offboard).then(|| stopped.elapsed())
    })
    .expect("still OFFBOARD 3 s after the bridge stopped");
    let c = rig.vehicle.handle.command();
    assert_eq!(c.mode, Px4Mode::AutoLoiter);
    assert_eq!(c.setpoint, VelocitySetpoint::ZERO);
    assert!(
        held >= Duration::from_millis(900) && held <= Duration::from_millis(1_500),
        "hold after {held:?}"
    );
    assert_eq!(rig.vehicle.handle.status().stats.offboard_losses, 1);
}

#[test]
fn garbage_datagrams_do_not_stop_the_bridge() {
    let mut rig = Rig::new("garbage", initial_plant());
    rig.engage();
    let port = rig.health_port();
    let setpoints_before = rig.vehicle.handle.status().stats.setpoints;
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let mut buf = [0u8; 300];
    for i in 0..10_000 {
        let n = rng.random_range(1..=buf.len());
        rng.fill(&mut buf[..n]);
        // Some look like MAVLink 2 or 1 frames, to reach deeper into the decoder.
        match i % 4 {
            0 => buf[0] = 0xFD,
            1 => buf[0] = 0xFE,
            _ => {}
        }
        sock.send_to(&buf[..n], ("127.0.0.1", port)).unwrap();
        if i % 50 == 49 {
            rig.pump();
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    // Still alive, still engaged, still streaming, and it counted the garbage.
    let ok = rig.until(Duration::from_secs(3), |r| {
        r.health.is_some_and(|h| {
            counters::MavlinkBridge::from_slots(h.counters).garbage_datagrams >= 9_500
        })
    });
    let h = rig.health.unwrap();
    let garbage = counters::MavlinkBridge::from_slots(h.counters).garbage_datagrams;
    assert!(ok, "garbage counter {garbage} (health {h:?})");
    assert!(garbage <= 10_000, "{h:?}");
    assert!(rig.bridge.alive(), "the bridge died");
    assert!(rig.engaged(), "{:?}", rig.vehicle.handle.status());
    rig.set([0.0, 0.0, -0.1], -0.2);
    rig.wait_followed();
    let after = rig.vehicle.handle.status().stats.setpoints;
    assert!(
        after > setpoints_before + 20,
        "{setpoints_before} → {after}"
    );
    let status = rig
        .bridge
        .terminate(Duration::from_secs(5))
        .expect("bridge exit");
    assert!(status.success(), "bridge exit {status:?}");
}

#[test]
fn bridge_on_the_sim_clock_waits_for_it_then_engages() {
    let prefix = unique_prefix("sim");
    let ipc = Ipc::new("test-sim", &prefix).unwrap();
    let mut clock = ipc.publisher(&topics::SIM_CLOCK).unwrap();
    let mut refs = ipc.publisher(&topics::PLAN_BODY_VELOCITY).unwrap();
    let sim_ns = Arc::new(AtomicU64::new(0));
    let ap = {
        let sim_ns = sim_ns.clone();
        EmulatedAutopilot::spawn(
            &signed(LinkConfig::new("udpin:127.0.0.1:0", 1, 1)),
            EmulatorConfig::no_ev_needed(),
            Arc::new(move || sim_ns.load(Ordering::Relaxed)),
        )
        .unwrap()
    };
    let port = ap.local_addr().unwrap().port();
    let handle = ap.handle();
    let mut bridge = spawn_bridge(BRIDGE, &prefix, port, &["--clock", "sim"]);
    let mut pilot_turn = 0u32;

    // No sim clock yet: the bridge decides nothing and sends nothing.
    std::thread::sleep(Duration::from_millis(1_500));
    assert!(bridge.alive());
    assert_eq!(handle.status().link.rx_messages, 0, "{:?}", handle.status());

    // The clock runs (1 kHz ticks, speed 1, starting at 5 s of sim time);
    // references stamped in sim time at 100 Hz.
    let start = Instant::now();
    let v = VelocitySetpoint {
        velocity_enu_mps: [0.1, -0.05, 0.02],
        yaw_rate_radps: -0.1,
    };
    let mut refs_on = true;
    let mut stopped_at: Option<u64> = None;
    let mut next_ref = 0u64;
    let mut zero_after = None;
    while start.elapsed() < LONG {
        let t = 5_000_000_000 + start.elapsed().as_nanos() as u64;
        sim_ns.store(t, Ordering::Relaxed);
        let mono = mono_ns();
        clock
            .publish_quiet(SimClock {
                header: Header {
                    stamp_ns: t,
                    trace: trace::start(0, NodeId::Simulator, mono, mono),
                    ..Default::default()
                },
                sim_ns: t,
                speed: 1.0,
                running: 1,
            })
            .unwrap();
        if refs_on && t >= next_ref {
            let mut m = BodyVelocityRef {
                velocity_w_mps: v.velocity_enu_mps,
                yaw_rate_radps: v.yaw_rate_radps,
                ..Default::default()
            };
            m.header.stamp_ns = t;
            refs.publish(m).unwrap();
            next_ref = t + 10_000_000;
        }
        let c = handle.command();
        // The pilot arms and switches to OFFBOARD (again every 200 ms until taken).
        pilot_turn += 1;
        if refs_on && pilot_turn.is_multiple_of(200) {
            use uam_px4_emu::PilotAction;
            if !c.armed {
                handle.pilot(PilotAction::Arm);
            }
            if c.mode != Px4Mode::Offboard {
                handle.pilot(PilotAction::SetMode(Px4Mode::Offboard));
            }
        }
        if refs_on && c.mode == Px4Mode::Offboard && c.armed && close_sp(&c.setpoint, &v, 1e-6) {
            // Engaged and following: now the references stop.
            refs_on = false;
            stopped_at = Some(t);
        }
        if let Some(s) = stopped_at
            && c.setpoint == VelocitySetpoint::ZERO
        {
            zero_after = Some(t - s);
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(stopped_at.is_some(), "never engaged: {:?}", handle.status());
    let zero = zero_after.expect("no hover after the references stopped");
    assert!(
        zero <= 150_000_000,
        "hover after {} ms of sim time",
        zero / 1_000_000
    );
    assert_eq!(handle.command().mode, Px4Mode::Offboard);
    let status = bridge
        .terminate(Duration::from_secs(5))
        .expect("bridge exit");
    assert!(status.success(), "{status:?}");
}

/// Health flags and detail of the bridge, once it has published.
fn latest_health(r: &Rig) -> (u64, String) {
    let h = r.health.as_ref().expect("health");
    (h.flags, h.detail.as_str().to_string())
}

#[test]
fn a_reference_stamped_ten_seconds_ahead_by_another_client_is_dropped_and_reported() {
    let mut rig = Rig::new("future", initial_plant());
    rig.set([0.2, 0.0, 0.0], 0.0);
    rig.engage();
    rig.wait_followed();
    // An independent iceoryx2 client cannot publish next to the planner:
    // the actuator topic takes one publisher.
    let ipc = Ipc::new("intruder", &rig.prefix).unwrap();
    assert!(ipc.publisher(&topics::PLAN_BODY_VELOCITY).is_err());
    // The one publisher sends one reference stamped 10 s ahead (a wrong clock).
    let mut m = BodyVelocityRef {
        velocity_w_mps: [0.9, 0.9, 0.0],
        ..Default::default()
    };
    m.header.stamp_ns = 10_000_000_000;
    rig.cmd.publish(m).unwrap();
    // Later, correct references still fly the vehicle.
    rig.set([-0.3, 0.1, 0.0], 0.0);
    rig.wait_followed();
    let ok = rig.until(Duration::from_secs(2), |r| {
        r.health
            .as_ref()
            .is_some_and(|h| h.flags & uam_mavlink_bridge::stack::FLAG_FUTURE_REFERENCES != 0)
    });
    let (flags, detail) = latest_health(&rig);
    assert!(
        ok && detail.contains("future-refs=1"),
        "{flags:#x} {detail}"
    );
    assert!(rig.engaged());
}

#[test]
fn a_bench_override_survives_a_restart_and_only_the_operator_clears_it() {
    use uam_config::override_latch::OverrideLatch;
    use uam_px4_emu::PilotAction;
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().to_str().unwrap().to_string();
    let bench = [
        "--set",
        "mavlink.request_offboard=true",
        "--set",
        "mavlink.request_arm=true",
    ];
    let env = [("RUNTIME_DIRECTORY", run_dir.as_str())];
    let mut rig = Rig::new("override", initial_plant());
    // The rig's own bridge is replaced by one with the bench keys; it is
    // stopped only once it is up, so that it is not killed while it creates
    // its IPC services (which would leave them half made for the others).
    assert!(
        rig.until(LONG, |r| r.health.is_some()),
        "the first bridge never reported health"
    );
    rig.bridge = spawn_bridge_env(BRIDGE, &rig.prefix, rig.vehicle.port(), &bench, &env);
    rig.start_refgen();
    // Bench keys: the bridge takes OFFBOARD and arms by itself.
    assert!(
        rig.until(LONG, |r| r.engaged()),
        "{:?}",
        rig.vehicle.handle.status()
    );
    // The pilot takes over.
    rig.vehicle
        .handle
        .pilot(PilotAction::SetMode(Px4Mode::Position));
    let latch = OverrideLatch::in_dir(dir.path());
    assert!(
        rig.until(Duration::from_secs(3), |_| latch.read().is_some()),
        "no latch file"
    );
    let reason = latch.read().unwrap();
    assert!(reason.contains("POSCTL"), "{reason}");
    // References keep coming; the bridge restarts; nothing takes control back.
    let status = rig.bridge.terminate(Duration::from_secs(5)).expect("exit");
    assert!(status.success(), "{status:?}");
    rig.bridge = spawn_bridge_env(BRIDGE, &rig.prefix, rig.vehicle.port(), &bench, &env);
    let taken = rig.until(Duration::from_secs(4), |r| {
        r.vehicle.handle.command().mode == Px4Mode::Offboard
    });
    assert!(!taken, "the bridge took OFFBOARD back after a restart");
    assert!(
        rig.health.is_some_and(|h| h.flags & 0xff == 5),
        "{:?}",
        rig.health
    );
    assert!(rig.bridge.alive());
    // The operator clears the override (what `uam override clear` does).
    assert!(latch.clear().unwrap());
    assert!(
        rig.until(LONG, |r| r.engaged()),
        "{:?}",
        rig.vehicle.handle.status()
    );
}
