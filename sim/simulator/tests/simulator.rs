//! The simulator binary: mocap at 120 Hz of sim time, a clock, the ground
//! truth, an emulated autopilot that answers on UDP, emulated servos on a pty,
//! and a clean exit at the end of the scenario.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use uam_mavlink_link::{LinkConfig, MavLink, MavMessage};
use uam_msgs::topics;
use uam_runtime::Ipc;
use uam_test_support::{ChildGuard, unique_prefix};

fn scenario_file(duration_s: f64) -> std::path::PathBuf {
    let text = uam_config::PAPER_SCENARIO_TOML
        .replace("duration_s = 32.0", &format!("duration_s = {duration_s}"));
    assert_ne!(
        text,
        uam_config::PAPER_SCENARIO_TOML,
        "the shipped scenario changed its duration line"
    );
    let path = std::env::temp_dir().join(format!("{}.toml", unique_prefix("uam-sim-test")));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn publishes_mocap_clock_and_truth_serves_autopilot_and_ends_cleanly() {
    let prefix = unique_prefix("simtest");
    let ipc = Ipc::new("sim-test", &prefix).unwrap();
    let body = ipc.subscriber(&topics::MOCAP_BODY).unwrap();
    let truth = ipc.subscriber(&topics::SIM_TRUTH).unwrap();
    let clock = ipc.subscriber(&topics::SIM_CLOCK).unwrap();
    let scenario = scenario_file(3.0);
    let (mut child, endpoints) = start_sim(&prefix, &["--speed", "3"], &scenario);
    let uam_simulator::Endpoints {
        servo_device: device,
        mavlink_url: url,
        mocap,
    } = endpoints;
    assert!(std::path::Path::new(&device).exists(), "{device}");
    assert_eq!(mocap, None, "direct mocap reports no server");

    // The emulated autopilot answers with a PX4 heartbeat.
    let link = MavLink::open(&LinkConfig::new(&url, 1, 191)).unwrap();
    link.send(&uam_mavlink_link::messages::onboard_heartbeat())
        .unwrap();
    let start = Instant::now();
    let mut heartbeat = false;
    while !heartbeat && start.elapsed() < Duration::from_secs(5) {
        link.send(&uam_mavlink_link::messages::onboard_heartbeat())
            .unwrap();
        if let Ok(Some((h, MavMessage::HEARTBEAT(_)))) =
            link.recv_timeout(Duration::from_millis(100))
        {
            heartbeat = h.system_id == 1;
        }
    }
    assert!(
        heartbeat,
        "no heartbeat from the emulated autopilot at {url}"
    );

    let mut stamps = Vec::new();
    let mut truths = 0;
    let mut last_clock = None;
    let status = loop {
        while let Some(m) = body.receive() {
            stamps.push(m.msg.header.stamp_ns);
        }
        while truth.receive().is_some() {
            truths += 1;
        }
        if let Some(c) = clock.latest() {
            last_clock = Some(c.msg);
        }
        if let Some(st) = child.try_status().unwrap() {
            break st;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the simulator did not end"
        );
        std::thread::sleep(Duration::from_millis(2));
    };
    assert!(status.success(), "{status:?}");
    // 3 s at 120 Hz of sim time.
    assert!(
        (340..=362).contains(&stamps.len()),
        "{} mocap samples",
        stamps.len()
    );
    let period = 1e9 / 120.0;
    for w in stamps.windows(2) {
        let dt = (w[1] - w[0]) as f64;
        assert!((dt - period).abs() < 1.5e6, "mocap spacing {dt} ns");
    }
    assert!(truths >= stamps.len() - 2);
    let c = last_clock.expect("no sim clock");
    assert!(c.sim_ns >= 2_900_000_000 && c.speed == 3.0, "{c:?}");
    let _ = std::fs::remove_file(scenario);
}

#[test]
fn the_scenario_pilot_arms_switches_to_offboard_once_setpoints_stream_and_takes_over() {
    use uam_mavlink_link::messages::{onboard_heartbeat, velocity_setpoint};
    use uam_mavlink_link::telemetry::{Telemetry, parse_telemetry};
    use uam_mavlink_link::{Px4Mode, Target, VelocitySetpoint};
    let prefix = unique_prefix("simpilot");
    let text = uam_config::PAPER_SCENARIO_TOML
        .replace("duration_s = 32.0", "duration_s = 7.0")
        .replace("retry_s = 0.5", "retry_s = 0.5\ntakeover_at_s = 5.0");
    let path = std::env::temp_dir().join(format!("{}.toml", unique_prefix("uam-sim-pilot")));
    std::fs::write(&path, text).unwrap();
    let (mut child, endpoints) = start_sim(&prefix, &["--speed", "2"], &path);
    let url = endpoints.mavlink_url;
    let link = MavLink::open(&LinkConfig::new(&url, 1, 191)).unwrap();
    // The companion's part: a heartbeat, external vision and, from 1 s of wall time (2 s of sim time) on, a
    // zero setpoint stream at 50 Hz (PX4 refuses OFFBOARD without one).
    let start = Instant::now();
    let mut seen: Vec<(Px4Mode, bool)> = Vec::new();
    let mut next_sp = Instant::now();
    while start.elapsed() < Duration::from_secs(10) {
        if child.try_status().unwrap().is_some() {
            break;
        }
        if Instant::now() >= next_sp {
            link.send(&onboard_heartbeat()).unwrap();
            // External vision from the start, as the bridge forwards the
            // mocap (the emulated PX4 has no GPS).
            link.send(&uam_mavlink_link::vision_odometry(
                &uam_mavlink_link::VisionPose {
                    time_usec: 0,
                    position_enu_m: [0.0, 0.0, 1.0],
                    quat_wxyz: [1.0, 0.0, 0.0, 0.0],
                    reset_counter: 0,
                    quality: 100,
                },
            ))
            .unwrap();
            if start.elapsed() > Duration::from_millis(1_000) {
                let sp = velocity_setpoint(0, Target::default(), &VelocitySetpoint::ZERO);
                link.send(&sp).unwrap();
            }
            next_sp += Duration::from_millis(20);
        }
        if let Ok(Some((_, m))) = link.recv_timeout(Duration::from_millis(5))
            && let Some(Telemetry::Heartbeat(h)) = parse_telemetry(&m)
            && seen.last() != Some(&(h.mode, h.armed))
        {
            seen.push((h.mode, h.armed));
        }
    }
    let _ = std::fs::remove_file(&path);
    // Disarmed in hold, armed at 0.5 s, OFFBOARD only once the stream runs
    // (the first switch at 1.0 s sim is refused), POSCTL at the takeover.
    let want = [
        (Px4Mode::AutoLoiter, false),
        (Px4Mode::AutoLoiter, true),
        (Px4Mode::Offboard, true),
        (Px4Mode::Position, true),
    ];
    let mut it = seen.iter();
    for w in want {
        assert!(it.any(|s| *s == w), "{w:?} missing in order from {seen:?}");
    }
}

/// `--mocap natnet`: no `mocap/*` on IPC; a NatNet client gets the frames
/// at 120 Hz in a Y-up world (ENU (x, y, z) → (x, z, −y)), the target lost
/// (tracking-valid clear) during its dropout and tracked again after.
#[test]
fn natnet_mode_serves_a_y_up_world_with_the_dropout_as_a_lost_body() {
    use uam_mocap_proto::MocapClient;
    use uam_mocap_proto::natnet::{NatNetClient, NatNetConfig};
    let prefix = unique_prefix("simnatnet");
    let ipc = Ipc::new("sim-test", &prefix).unwrap();
    let body = ipc.subscriber(&topics::MOCAP_BODY).unwrap();
    let truth = ipc.subscriber(&topics::SIM_TRUTH).unwrap();
    let scenario = scenario_file(3.0);
    let args = ["--speed", "1", "--mocap", "natnet"];
    let (mut child, endpoints) = start_sim(
        &prefix,
        &[&args[..], &["--fault", "mocap-dropout:target@1.5+0.5"]].concat(),
        &scenario,
    );
    let m = endpoints.mocap.expect("the NatNet server in the status");
    assert_eq!(m.kind, uam_simulator::MocapServe::Natnet);
    assert_eq!(m.up_axis, "y");
    assert_ne!(m.port, 0);
    let mut client = NatNetClient::connect(NatNetConfig {
        server: "127.0.0.1".into(),
        command_port: m.port,
        bodies: vec![m.body.clone(), m.target.clone()],
        ..NatNetConfig::default()
    })
    .unwrap();
    let start = Instant::now();
    let mut samples = Vec::new();
    let mut truths = 0;
    let status = loop {
        let _ = client.poll(Duration::from_millis(5), &mut samples);
        while truth.receive().is_some() {
            truths += 1;
        }
        if let Some(st) = child.try_status().unwrap() {
            break st;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "did not end");
    };
    assert!(status.success(), "{status:?}");
    assert!(
        body.receive().is_none(),
        "mocap/body published in natnet mode"
    );
    let bodies: Vec<_> = samples.iter().filter(|s| s.body == 0).collect();
    let targets: Vec<_> = samples.iter().filter(|s| s.body == 1).collect();
    // 3 s at 120 Hz, from the moment the client connected.
    assert!(
        (300..=362).contains(&bodies.len()),
        "{} frames",
        bodies.len()
    );
    assert_eq!(bodies.len(), targets.len());
    assert!(truths >= 300, "sim/truth still published: {truths}");
    // The body hovers at ENU (0, 0, 1): Y-up (0, 1, 0), level and facing +x.
    for b in &bodies {
        assert!(b.tracked);
        let [x, y, z] = b.position_m;
        assert!(
            x.abs() < 0.01 && (y - 1.0).abs() < 0.01 && z.abs() < 0.01,
            "{b:?}"
        );
        assert!((b.quat_xyzw[3].abs() - 1.0).abs() < 1e-3, "{b:?}");
    }
    // The target at ENU (2.6, 0, 0.75): Y-up (2.6, 0.75, 0); lost for 0.5 s
    // (60 frames), then tracked again.
    let lost = targets.iter().filter(|t| !t.tracked).count();
    assert!((55..=65).contains(&lost), "{lost} untracked target frames");
    let first_lost = targets.iter().position(|t| !t.tracked).unwrap();
    assert!(targets[first_lost + lost..].iter().all(|t| t.tracked));
    for t in targets.iter().filter(|t| t.tracked) {
        let [x, y, z] = t.position_m;
        assert!(
            (x - 2.6).abs() < 0.01 && (y - 0.75).abs() < 0.01 && z.abs() < 0.01,
            "{t:?}"
        );
    }
    let _ = std::fs::remove_file(scenario);
}

#[test]
fn a_ground_station_given_with_gcs_hears_the_autopilot_and_is_answered() {
    use uam_mavlink_link::mavlink::dialects::common::MavCmd;
    use uam_mavlink_link::messages::command_long;
    // The ground station listens, as QGroundControl on 14550.
    let gcs = MavLink::open(&LinkConfig::new("udpin:127.0.0.1:0", 255, 190)).unwrap();
    let port = gcs.local_addr().unwrap().port();
    let prefix = unique_prefix("simgcs");
    let scenario = scenario_file(20.0);
    let spec = format!("udp:127.0.0.1:{port}");
    let (_child, _) = start_sim(&prefix, &["--gcs", &spec], &scenario);
    let start = Instant::now();
    let mut heartbeat = false;
    while !heartbeat && start.elapsed() < Duration::from_secs(5) {
        if let Ok(Some((h, MavMessage::HEARTBEAT(_)))) =
            gcs.recv_timeout(Duration::from_millis(100))
        {
            heartbeat = h.system_id == 1;
        }
    }
    assert!(heartbeat, "no heartbeat at the ground station");
    gcs.send(&command_long(
        uam_mavlink_link::Target::default(),
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ))
    .unwrap();
    let mut version = false;
    while !version && start.elapsed() < Duration::from_secs(10) {
        if let Ok(Some((_, MavMessage::AUTOPILOT_VERSION(_)))) =
            gcs.recv_timeout(Duration::from_millis(100))
        {
            version = true;
        }
    }
    assert!(version, "the ground station's request was not answered");
    let _ = std::fs::remove_file(scenario);
}

/// Starts the simulator on `prefix` with `args` and `scenario`; returns it
/// and the endpoints of the STATUS line it prints first.
fn start_sim(
    prefix: &str,
    args: &[&str],
    scenario: &std::path::Path,
) -> (ChildGuard, uam_simulator::Endpoints) {
    let mut child = ChildGuard::spawn(
        Command::new(env!("CARGO_BIN_EXE_uam-simulator"))
            .args(["--ipc-prefix", prefix])
            .args(args)
            .arg("--scenario")
            .arg(scenario)
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
    )
    .unwrap();
    let mut line = String::new();
    BufReader::new(child.child_mut().stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let endpoints = uam_simulator::Endpoints::from_status(&line).unwrap();
    (child, endpoints)
}
