//! Faults injected by the simulator (`--fault SPEC`), seen from outside as
//! the drivers would see them: mocap frames on IPC, servos on the pty,
//! MAVLink on UDP, the ground truth.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use uam_config::{Airframe, PAPER_AIRFRAME_TOML, Scenario};
use uam_mavlink_link::messages::{arm_disarm, onboard_heartbeat, velocity_setpoint};
use uam_mavlink_link::telemetry::{Telemetry, parse_telemetry};
use uam_mavlink_link::{
    LinkConfig, MavLink, MavMessage, Px4Mode, Target, VelocitySetpoint, VisionPose, vision_odometry,
};
use uam_msgs::{GripperCmd, SimClock, SimTruth, topics};
use uam_runtime::{Ipc, Subscriber};
use uam_servo_bus::dynamixel::{Decoder, Instruction, Packet, Status, table};
use uam_servo_bus::transport::{SerialConfig, SerialLink};
use uam_simulator::{Endpoints, Plant};

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A running simulator on its own IPC prefix and scenario file.
struct Sim {
    child: Kill,
    endpoints: Endpoints,
    ipc: Ipc,
    clock: Subscriber<SimClock>,
    scenario: std::path::PathBuf,
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.scenario);
    }
}

fn scenario_text(duration_s: f64) -> String {
    let text = uam_config::PAPER_SCENARIO_TOML
        .replace("duration_s = 32.0", &format!("duration_s = {duration_s}"));
    assert_ne!(
        text,
        uam_config::PAPER_SCENARIO_TOML,
        "the duration line changed"
    );
    text
}

impl Sim {
    fn start(name: &str, scenario: String, speed: f64, faults: &[&str]) -> Sim {
        Self::start_with(name, scenario, None, speed, faults)
    }

    /// Like [`Sim::start`], with an airframe file's text (default: the shipped one).
    fn start_with(
        name: &str,
        scenario: String,
        airframe: Option<String>,
        speed: f64,
        faults: &[&str],
    ) -> Sim {
        let prefix = format!("simfault-{name}-{}", std::process::id());
        let ipc = Ipc::new("sim-fault-test", &prefix).unwrap();
        let clock = ipc.subscriber(&topics::SIM_CLOCK).unwrap();
        let path =
            std::env::temp_dir().join(format!("uam-sim-fault-{name}-{}.toml", std::process::id()));
        std::fs::write(&path, scenario).unwrap();
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_uam-simulator"));
        cmd.args(["--ipc-prefix", &prefix, "--speed", &speed.to_string()])
            .arg("--scenario")
            .arg(&path);
        if let Some(text) = airframe {
            let file = std::env::temp_dir().join(format!(
                "uam-sim-fault-{name}-{}-airframe.toml",
                std::process::id()
            ));
            std::fs::write(&file, text).unwrap();
            cmd.arg("--airframe").arg(&file);
        }
        for f in faults {
            cmd.args(["--fault", f]);
        }
        let mut child = Kill(
            cmd.stdout(Stdio::piped())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
        );
        let mut line = String::new();
        std::io::BufRead::read_line(
            &mut std::io::BufReader::new(child.0.stdout.take().unwrap()),
            &mut line,
        )
        .unwrap();
        let endpoints = Endpoints::from_status(&line).unwrap();
        Sim {
            child,
            endpoints,
            ipc,
            clock,
            scenario: path,
        }
    }

    /// Sim time, s (0 before the first clock sample).
    fn now_s(&self) -> f64 {
        self.clock
            .latest()
            .map_or(0.0, |c| c.msg.sim_ns as f64 * 1e-9)
    }

    fn ended(&mut self) -> bool {
        self.child.0.try_wait().unwrap().is_some()
    }

    /// Waits until sim time `t` s (at most 20 s of wall time).
    fn wait_until(&self, t: f64) {
        let start = Instant::now();
        while self.now_s() < t {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "sim time stuck at {}",
                self.now_s()
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn mavlink(&self) -> MavLink {
        MavLink::open(&LinkConfig::new(&self.endpoints.mavlink_url, 1, 191)).unwrap()
    }
}

#[test]
fn a_process_fault_is_refused_naming_the_spec() {
    let out = Command::new(env!("CARGO_BIN_EXE_uam-simulator"))
        .args([
            "--ipc-prefix",
            "simfault-refused",
            "--fault",
            "kill:planner@3",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("kill:planner@3") && err.contains("launcher"),
        "{err}"
    );
}

#[test]
fn a_mocap_dropout_sends_untracked_frames_of_that_body_for_its_duration() {
    let mut sim = Sim::start(
        "dropout",
        scenario_text(2.5),
        4.0,
        &["mocap-dropout:body@1+0.5"],
    );
    let body = sim.ipc.subscriber(&topics::MOCAP_BODY).unwrap();
    let target = sim.ipc.subscriber(&topics::MOCAP_TARGET).unwrap();
    let (mut frames, mut target_untracked) = (Vec::new(), 0);
    let start = Instant::now();
    while !sim.ended() {
        while let Some(m) = body.receive() {
            frames.push((
                m.msg.header.stamp_ns as f64 * 1e-9,
                m.msg.tracked,
                m.msg.position_w_m,
            ));
        }
        while let Some(m) = target.receive() {
            target_untracked += usize::from(m.msg.tracked == 0);
        }
        assert!(start.elapsed() < Duration::from_secs(20));
        std::thread::sleep(Duration::from_millis(2));
    }
    let untracked: Vec<_> = frames.iter().filter(|f| f.1 == 0).collect();
    // 0.5 s at 120 Hz.
    assert!(
        (58..=62).contains(&untracked.len()),
        "{} untracked",
        untracked.len()
    );
    for (t, _, p) in &untracked {
        assert!((1.0..1.5).contains(t), "untracked at {t}");
        assert_eq!(*p, [0.0; 3], "no pose in an untracked frame");
    }
    assert!(
        frames.iter().any(|f| f.0 > 1.6 && f.1 == 1),
        "tracked again after"
    );
    assert!(frames.iter().any(|f| f.0 < 0.9 && f.1 == 1));
    assert_eq!(target_untracked, 0, "the target is tracked throughout");
}

/// Sends one request to the emulated servos and returns the status packet.
fn transact(link: &mut SerialLink, id: u8, inst: Instruction) -> Option<Status> {
    let p = Packet::Instruction {
        id,
        instruction: inst,
    };
    link.write_all(&p.encode().unwrap()).unwrap();
    let mut d = Decoder::new();
    let deadline = Instant::now() + Duration::from_millis(30);
    let mut buf = [0u8; 256];
    loop {
        let n = link.read_until(&mut buf, deadline).unwrap();
        if n == 0 {
            return None;
        }
        d.push(&buf[..n]);
        if let Some(Ok(Packet::Status(s))) = d.next_packet() {
            return Some(s);
        }
    }
}

fn read(link: &mut SerialLink, id: u8, address: u16, length: u16) -> Option<Vec<u8>> {
    transact(link, id, Instruction::Read { address, length }).map(|s| s.params)
}

#[test]
fn a_silent_servo_does_not_answer_and_a_rebooted_one_comes_back_with_torque_off() {
    let sim = Sim::start(
        "servo",
        scenario_text(4.0),
        1.0,
        &["servo-silent:q2@1+1.5", "servo-reboot:q3@1"],
    );
    let truth = sim.ipc.subscriber(&topics::SIM_TRUTH).unwrap();
    let ids: Vec<u8> = uam_config::bus::joint_mappings(&Airframe::paper())
        .iter()
        .map(|m| m.servo_id)
        .collect();
    let (q2, q3) = (ids[1], ids[2]);
    let mut link = SerialLink::open(&SerialConfig::new(&sim.endpoints.servo_device)).unwrap();
    assert!(
        transact(&mut link, q2, Instruction::Ping).is_some(),
        "q2 answers before"
    );
    let on = Instruction::Write {
        address: table::TORQUE_ENABLE,
        data: vec![1],
    };
    assert!(transact(&mut link, q3, on).is_some());
    assert_eq!(read(&mut link, q3, table::TORQUE_ENABLE, 1), Some(vec![1]));
    // The truth's torque mask, once it shows `want` (or the last seen after 2 s).
    let mask = |t: &Subscriber<SimTruth>, want: u64| {
        let start = Instant::now();
        let mut last = None;
        while start.elapsed() < Duration::from_secs(2) && last != Some(want) {
            while let Some(m) = t.receive() {
                last = Some(m.msg.servo_torque_mask);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        last.expect("truth")
    };
    assert_eq!(
        mask(&truth, 1 << 2),
        1 << 2,
        "the truth's torque mask has q3"
    );

    sim.wait_until(1.3);
    for _ in 0..3 {
        assert!(
            transact(&mut link, q2, Instruction::Ping).is_none(),
            "q2 is silent"
        );
    }
    // q3 rebooted: answers again, torque off, no hardware error, goal = present.
    assert_eq!(read(&mut link, q3, table::TORQUE_ENABLE, 1), Some(vec![0]));
    assert_eq!(
        read(&mut link, q3, table::HARDWARE_ERROR_STATUS, 1),
        Some(vec![0])
    );
    let goal = read(&mut link, q3, table::GOAL_POSITION, 4).unwrap();
    let present = read(&mut link, q3, table::PRESENT_POSITION, 4).unwrap();
    assert_eq!(goal, present);
    assert_eq!(mask(&truth, 0), 0, "torque off in the truth too");

    sim.wait_until(2.7);
    assert!(
        transact(&mut link, q2, Instruction::Ping).is_some(),
        "q2 answers after"
    );
}

#[test]
fn a_mavlink_cut_silences_the_link_both_ways_for_its_duration() {
    let mut sim = Sim::start("cut", scenario_text(4.5), 1.0, &["mavlink-cut@1.5+1.5"]);
    let link = sim.mavlink();
    let mut got: Vec<(f64, bool)> = Vec::new();
    let mut next = Instant::now();
    let start = Instant::now();
    while !sim.ended() && start.elapsed() < Duration::from_secs(15) {
        if Instant::now() >= next {
            link.send(&onboard_heartbeat()).unwrap();
            next += Duration::from_millis(50);
        }
        if let Ok(Some((_, m))) = link.recv_timeout(Duration::from_millis(5)) {
            let hb = matches!(parse_telemetry(&m), Some(Telemetry::Heartbeat(_)));
            got.push((sim.now_s(), hb));
        }
    }
    assert!(got.iter().any(|(t, _)| *t < 1.5), "traffic before the cut");
    let during: Vec<_> = got
        .iter()
        .filter(|(t, _)| (1.56..2.94).contains(t))
        .collect();
    assert!(during.is_empty(), "nothing during the cut: {during:?}");
    assert!(
        got.iter().any(|(t, hb)| *t > 3.0 && *hb),
        "heartbeats again after"
    );
}

#[test]
fn the_pilot_overrides_gives_offboard_back_and_a_failsafe_holds() {
    let mut sim = Sim::start(
        "pilot",
        scenario_text(8.0),
        2.0,
        &[
            "pilot-override@3",
            "pilot-offboard@4.5",
            "autopilot-failsafe@6",
        ],
    );
    let link = sim.mavlink();
    let mut seen: Vec<Px4Mode> = Vec::new();
    let mut next = Instant::now();
    let start = Instant::now();
    while !sim.ended() && start.elapsed() < Duration::from_secs(15) {
        if Instant::now() >= next {
            link.send(&onboard_heartbeat()).unwrap();
            link.send(&vision()).unwrap();
            let sp = velocity_setpoint(0, Target::default(), &VelocitySetpoint::ZERO);
            link.send(&sp).unwrap();
            next += Duration::from_millis(20);
        }
        if let Ok(Some((_, m))) = link.recv_timeout(Duration::from_millis(5))
            && let Some(Telemetry::Heartbeat(h)) = parse_telemetry(&m)
            && seen.last() != Some(&h.mode)
        {
            seen.push(h.mode);
        }
    }
    let want = [
        Px4Mode::Offboard,
        Px4Mode::Position,
        Px4Mode::Offboard,
        Px4Mode::AutoLoiter,
    ];
    let mut it = seen.iter();
    for w in want {
        assert!(it.any(|s| *s == w), "{w:?} missing in order from {seen:?}");
    }
    assert_eq!(seen.last(), Some(&Px4Mode::AutoLoiter), "{seen:?}");
}

#[test]
fn an_opened_gripper_away_from_the_platform_drops_the_object_and_the_truth_shows_the_wire() {
    // The object starts in the jaws' reach: at the EE of the initial pose.
    let a = Airframe::paper();
    let s = Scenario::paper(Some(&a)).unwrap();
    let e = Plant::new(&a, &s).ee_position(&s.sim.initial.q_rad);
    let text = scenario_text(7.0).replace(
        "position_w_m = [2.6, 0.0, 0.75]",
        &format!("position_w_m = [{:?}, {:?}, {:?}]", e[0], e[1], e[2]),
    );
    assert!(
        text.contains(&format!("{:?}", e[0])),
        "the target line changed"
    );
    // The jaws that follow `plan/gripper` themselves: an airframe without a
    // gripper servo (with one, only the servo's measured hold grasps, which
    // `tests/tests/sitl.rs` shows with the arm driver on the bus).
    let start = PAPER_AIRFRAME_TOML
        .find("[arm.gripper]")
        .expect("[arm.gripper]");
    let end = start + PAPER_AIRFRAME_TOML[start..].find("[body]").expect("[body]");
    let airframe = format!(
        "{}{}",
        &PAPER_AIRFRAME_TOML[..start],
        &PAPER_AIRFRAME_TOML[end..]
    );
    let mut sim = Sim::start_with("drop", text, Some(airframe), 2.0, &[]);
    let truth = sim.ipc.subscriber(&topics::SIM_TRUTH).unwrap();
    let mut gripper = sim.ipc.publisher(&topics::PLAN_GRIPPER).unwrap();
    let link = sim.mavlink();
    let sp = VelocitySetpoint {
        velocity_enu_mps: [0.0, 0.6, 0.3],
        yaw_rate_radps: 0.2,
    };
    let mut last: Option<SimTruth> = None;
    let mut next = Instant::now();
    let mut armed_by_us = false;
    let start = Instant::now();
    while !sim.ended() && start.elapsed() < Duration::from_secs(15) {
        if Instant::now() >= next {
            link.send(&onboard_heartbeat()).unwrap();
            link.send(&vision()).unwrap();
            link.send(&velocity_setpoint(0, Target::default(), &sp))
                .unwrap();
            // Close at once; open at 4 s, 1.7 m to the side and 0.9 m up.
            let close = sim.now_s() < 4.0;
            let _ = gripper.publish(GripperCmd {
                close: u64::from(close),
                ..Default::default()
            });
            if !armed_by_us && sim.now_s() > 2.0 {
                link.send(&arm_disarm(Target::default(), true)).unwrap();
                armed_by_us = true;
            }
            next += Duration::from_millis(20);
        }
        let _ = link.recv_timeout(Duration::from_millis(2));
        while let Some(m) = truth.receive() {
            last = Some(m.msg);
        }
    }
    let t = last.expect("truth");
    assert_eq!(t.grasped, 1, "grasped at the start");
    assert_eq!(t.object_dropped, 1);
    assert_eq!(t.target_position_w_m[2], 0.0, "on the floor: {t:?}");
    assert!(
        t.target_position_w_m[1] > 1.0,
        "fell where it was let go: {t:?}"
    );
    assert!(t.body_position_w_m[2] > 1.5, "the vehicle flew on up");
    for i in 0..3 {
        assert!(
            (t.wire_velocity_w_mps[i] - sp.velocity_enu_mps[i]).abs() < 1e-6,
            "{t:?}"
        );
    }
    assert!((t.wire_yaw_rate_radps - 0.2).abs() < 1e-6);
    assert!(t.wire_setpoint_ns > 6_000_000_000 && t.wire_setpoint_ns <= t.header.stamp_ns);
    assert_eq!(t.armed, 1);
    assert_eq!(
        t.companion_commands, 1,
        "our one arm command; the pilot's switches are not counted"
    );
    for i in 0..4 {
        assert!(
            (t.servo_goal_rad[i] - s.sim.initial.q_rad[i]).abs() < 2e-3,
            "{t:?}"
        );
    }
}

/// External vision as the bridge streams it (the emulated PX4 has no GPS:
/// without it, it refuses OFFBOARD). The pose itself does not matter here.
fn vision() -> MavMessage {
    vision_odometry(&VisionPose {
        time_usec: 0,
        position_enu_m: [0.0, 0.0, 1.0],
        quat_wxyz: [1.0, 0.0, 0.0, 0.0],
        reset_counter: 0,
        quality: 100,
    })
}
