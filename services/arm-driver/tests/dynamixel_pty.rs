//! The driver binary on a Dynamixel Protocol 2.0 bus: emulated X-series
//! servos on a pseudo-terminal in this process.

mod common;

use std::time::Duration;

use common::{
    BeforeStop, DriverProcess, Stack, faults_reported, follow_hold_trace, sets,
    stop_releases_only_when_disarmed,
};
use uam_servo_emu::{DynamixelEmuConfig, EmulatedDynamixelBus, Faults};
use uam_test_support::unique_prefix;

/// Two ticks of a 4096-tick servo, plus the first-order lag at rest.
const POS_TOL: f64 = 0.004;

fn emu() -> EmulatedDynamixelBus {
    EmulatedDynamixelBus::spawn(DynamixelEmuConfig {
        initial_positions_rad: vec![0.0, 0.1, 0.2, 0.4],
        ..DynamixelEmuConfig::default()
    })
    .unwrap()
}

#[test]
fn joints_follow_hold_when_stale_and_hop_traces_follow_writes() {
    let e = emu();
    follow_hold_trace(&e, "dynamixel", &unique_prefix("dxl-follow"), POS_TOL);
}

#[test]
fn silent_servo_and_corruption_are_reported_and_the_others_keep_going() {
    let e = emu();
    faults_reported(&e, "dynamixel", &unique_prefix("dxl-faults"), true);
}

#[test]
fn a_servo_silent_at_start_is_degraded_not_fatal() {
    let e = emu();
    e.set_fault(4, Faults::silent());
    let p = unique_prefix("dxl-silent-start");
    let mut stack = Stack::new(&p);
    let mut driver = DriverProcess::spawn(&p, &sets("dynamixel", e.device_path()));
    stack.wait_first_state(Duration::from_secs(30));
    stack.stream([0.0, 0.3, 0.0, 0.0], 100.0, 0.5);
    stack.idle(0.3);
    let last = *stack.states.last().unwrap();
    assert_eq!(last.servo_ok_mask, 0b0111);
    assert!((e.positions()[1] - last.goal_rad[1]).abs() < POS_TOL);
    assert!(last.goal_rad[1] > 0.2);
    let h = stack.last_health();
    assert_eq!(h.state, uam_msgs::ServiceState::Degraded as u64);
    assert!(h.detail.as_str().contains("[4]"), "{}", h.detail.as_str());
    // Still running.
    assert!(driver.0.alive());
}

#[test]
fn a_device_that_cannot_be_opened_is_a_clear_error() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_uam-arm-driver"))
        .args(["--ipc-prefix", &unique_prefix("dxl-nodev")])
        .args(["--set", "arm.bus.device=/dev/no-such-arm-bus"])
        .env_remove("NOTIFY_SOCKET")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/dev/no-such-arm-bus"), "{err}");
}

#[test]
fn a_stop_without_a_disarmed_autopilot_holds_torque() {
    let e = emu();
    stop_releases_only_when_disarmed(
        &e,
        "dynamixel",
        &unique_prefix("dxl-hold"),
        BeforeStop::Silent,
    );
}

#[test]
fn a_stop_after_the_autopilot_reports_disarmed_releases() {
    let e = emu();
    stop_releases_only_when_disarmed(
        &e,
        "dynamixel",
        &unique_prefix("dxl-disarmed"),
        BeforeStop::OnGround,
    );
}

#[test]
fn a_stop_after_a_forged_disarm_in_the_air_holds_torque() {
    let e = emu();
    stop_releases_only_when_disarmed(
        &e,
        "dynamixel",
        &unique_prefix("dxl-forged"),
        BeforeStop::DisarmedInAir,
    );
    // Torque Enable (64) still reads 1 on every servo.
    assert!(
        e.torque_enabled().iter().all(|&t| t),
        "{:?}",
        e.torque_enabled()
    );
}

#[test]
fn a_stop_after_a_stale_disarmed_heartbeat_holds_torque() {
    let e = emu();
    stop_releases_only_when_disarmed(
        &e,
        "dynamixel",
        &unique_prefix("dxl-stale-hb"),
        BeforeStop::StaleHeartbeat,
    );
    assert!(
        e.torque_enabled().iter().all(|&t| t),
        "{:?}",
        e.torque_enabled()
    );
}

#[test]
fn release_on_stop_releases_whatever_the_autopilot() {
    let e = emu();
    let p = unique_prefix("dxl-release-flag");
    let mut stack = Stack::new(&p);
    let mut driver = DriverProcess::spawn_with(
        &p,
        &sets("dynamixel", e.device_path()),
        &["--release-on-stop"],
    );
    stack.wait_first_state(Duration::from_secs(30));
    stack.send_autopilot(true);
    stack.idle(0.1);
    assert!(e.torque_enabled().iter().all(|&t| t));
    let status = driver.terminate(Duration::from_secs(10)).expect("exited");
    assert!(status.success());
    std::thread::sleep(Duration::from_millis(100));
    assert!(e.torque_enabled().iter().all(|&t| !t));
}

#[test]
fn a_restart_does_not_move_the_arm() {
    let e = emu();
    let p = unique_prefix("dxl-restart");
    let mut stack = Stack::new(&p);
    let mut driver = DriverProcess::spawn(&p, &sets("dynamixel", e.device_path()));
    stack.wait_first_state(Duration::from_secs(30));
    stack.stream([0.0, 0.3, -0.2, 0.1], 100.0, 0.5);
    stack.idle(0.2);
    assert!(driver.terminate(Duration::from_secs(10)).unwrap().success());
    // The servos hold; then one sags a little while nobody drives the bus,
    // as it would under load (its goal moves with it: torque is on).
    e.set_position(2, e.positions()[1] - 0.05);
    let held = e.positions();
    let goals = e.goals();
    let n0 = stack.states.len();
    let _driver = DriverProcess::spawn(&p, &sets("dynamixel", e.device_path()));
    let start = std::time::Instant::now();
    while stack.states.len() == n0 && start.elapsed() < Duration::from_secs(30) {
        stack.idle(0.01);
    }
    stack.idle(0.5);
    for (i, (a, b)) in held.iter().zip(e.positions()).enumerate() {
        assert!(
            (a - b).abs() < POS_TOL,
            "joint {i} moved on restart: {a} -> {b}"
        );
    }
    for (i, (a, b)) in goals.iter().zip(e.goals()).enumerate() {
        assert!((a - b).abs() < POS_TOL, "joint {i} goal jumped: {a} -> {b}");
    }
    assert!(e.torque_enabled().iter().all(|&t| t));
}

#[test]
fn no_servo_answering_at_start_is_a_start_failure() {
    let e = emu();
    for id in 1..=4 {
        e.set_fault(id, Faults::silent());
    }
    let p = unique_prefix("dxl-none");
    let mut driver = DriverProcess::spawn_with(&p, &sets("dynamixel", e.device_path()), &[]);
    let (status, err) = driver.wait_output(Duration::from_secs(30)).expect("exits");
    assert!(!status.success());
    assert!(err.contains("no servo answered"), "{err}");
    assert!(err.contains(e.device_path()), "{err}");
}

#[test]
fn servos_that_answer_only_after_the_start_are_waited_for() {
    // The arm's power comes on 0.6 s after the driver started.
    let e = emu();
    for id in 1..=4 {
        e.set_fault(id, Faults::silent());
    }
    let p = unique_prefix("dxl-late");
    let mut stack = Stack::new(&p);
    let _driver = DriverProcess::spawn(&p, &sets("dynamixel", e.device_path()));
    std::thread::sleep(Duration::from_millis(600));
    assert!(
        stack.states.is_empty(),
        "no joint state before the servos answer"
    );
    for id in 1..=4 {
        e.set_fault(id, Faults::none());
    }
    stack.wait_first_state(Duration::from_secs(30));
    // A servo that came up a moment after the others is brought in too.
    stack.idle(0.5);
    let last = stack.states.last().expect("joint states");
    assert_eq!(last.servo_ok_mask, 0b1111, "{last:?}");
    assert!(e.torque_enabled().iter().all(|&t| t));
}

#[test]
fn a_rebooted_servo_is_powered_again_where_it_stands() {
    let e = emu();
    let p = unique_prefix("dxl-reboot");
    let mut stack = Stack::new(&p);
    let _driver = DriverProcess::spawn(&p, &sets("dynamixel", e.device_path()));
    stack.wait_first_state(Duration::from_secs(30));
    stack.idle(0.2);
    // A brown-out reboots servo 3 (torque off) and the limp link sags; it
    // never misses an answer, so only the read-back of Torque Enable shows it.
    e.reboot(3);
    e.set_position(3, e.positions()[2] - 0.1);
    let sagged = e.positions()[2];
    e.set_position(3, sagged);
    // Torque off keeps it there; the driver must not pull it back to its old goal.
    let mut t = std::time::Instant::now();
    while !e.torque_enabled()[2] && t.elapsed() < Duration::from_secs(5) {
        stack.idle(0.01);
    }
    let took = t.elapsed();
    assert!(e.torque_enabled()[2], "torque not re-enabled");
    assert!(took < Duration::from_secs(2), "took {took:?}");
    t = std::time::Instant::now();
    while t.elapsed() < Duration::from_millis(500) {
        stack.idle(0.05);
    }
    assert!(
        (e.positions()[2] - sagged).abs() < POS_TOL,
        "{:?}",
        e.positions()
    );
    let last = *stack.states.last().unwrap();
    assert!((last.goal_rad[2] - sagged).abs() < POS_TOL);
    assert_eq!(last.servo_ok_mask, 0b1111);
    let h = stack.last_health();
    assert!(h.flags & (1 << 5) != 0, "flags {:#x}", h.flags);
    assert!(
        h.detail.as_str().contains("re-enabled: ids [3]"),
        "{}",
        h.detail.as_str()
    );
    eprintln!("torque re-enabled {took:?} after the reboot");
}

#[test]
fn a_hardware_error_is_reported_and_its_joint_is_not_live() {
    let e = emu();
    let p = unique_prefix("dxl-hwerr");
    let mut stack = Stack::new(&p);
    let _driver = DriverProcess::spawn(&p, &sets("dynamixel", e.device_path()));
    stack.wait_first_state(Duration::from_secs(30));
    stack.idle(0.2);
    e.set_hardware_error(2, 0x20);
    stack.idle(1.5);
    let h = stack.last_health();
    assert_eq!(h.state, uam_msgs::ServiceState::Degraded as u64);
    assert!(
        h.flags & (1 << 4) != 0 && h.flags & (1 << 7) != 0,
        "{:#x}",
        h.flags
    );
    assert!(
        h.detail.as_str().contains("hw error: ids [2] 0x20"),
        "{}",
        h.detail.as_str()
    );
    let tail = &stack.states[stack.states.len() - 20..];
    assert!(
        tail.iter().all(|s| s.servo_ok_mask == 0b1101),
        "{:b}",
        tail[0].servo_ok_mask
    );
    // Never forced back on: only a reboot clears a shutdown.
    assert!(!e.torque_enabled()[1]);
}

#[test]
fn goals_go_only_to_servos_that_answered() {
    let e = emu();
    let p = unique_prefix("dxl-goals-answered");
    let mut stack = Stack::new(&p);
    let _driver = DriverProcess::spawn(&p, &sets("dynamixel", e.device_path()));
    stack.wait_first_state(Duration::from_secs(30));
    stack.idle(0.2);
    // Servo 3 hears everything but none of its answers arrive intact.
    e.set_fault(3, Faults::corrupt_every(1));
    stack.idle(0.1);
    let goal3 = e.goals()[2];
    stack.stream([0.0, 0.3, 0.3, 0.1], 100.0, 0.5);
    stack.idle(0.2);
    let last = *stack.states.last().unwrap();
    assert!(last.goal_rad[2] - goal3 > 0.1, "the driver's goal moved");
    assert!(
        (e.goals()[2] - goal3).abs() < 1e-9,
        "sent to a servo that never answered"
    );
    assert!((e.goals()[1] - last.goal_rad[1]).abs() < POS_TOL);
    assert_eq!(last.servo_ok_mask & 0b0100, 0);
}

#[test]
fn a_second_driver_on_the_same_port_fails_with_a_clear_message() {
    let e = emu();
    let p = unique_prefix("dxl-second");
    let mut stack = Stack::new(&p);
    let _first = DriverProcess::spawn(&p, &sets("dynamixel", e.device_path()));
    stack.wait_first_state(Duration::from_secs(30));
    let mut second = DriverProcess::spawn_with(
        &unique_prefix("dxl-second-b"),
        &sets("dynamixel", e.device_path()),
        &[],
    );
    let (status, err) = second.wait_output(Duration::from_secs(30)).expect("exits");
    assert!(!status.success());
    assert!(err.contains("in use by another process"), "{err}");
    // The first one keeps going.
    let n = stack.states.len();
    stack.idle(0.2);
    assert!(stack.states.len() > n + 10);
}

#[test]
fn a_lost_device_is_reopened_and_one_gone_too_long_ends_the_driver() {
    let link = std::env::temp_dir().join(unique_prefix("armd-link"));
    let _ = std::fs::remove_file(&link);
    let e1 = emu();
    std::os::unix::fs::symlink(e1.device_path(), &link).unwrap();
    let p = unique_prefix("dxl-lost");
    let mut stack = Stack::new(&p);
    let dev = link.to_string_lossy().to_string();
    let mut driver =
        DriverProcess::spawn_with(&p, &sets("dynamixel", &dev), &["--device-timeout-s", "2"]);
    stack.wait_first_state(Duration::from_secs(30));
    stack.idle(0.2);
    // Unplugged: the pty goes away.
    drop(e1);
    std::fs::remove_file(&link).unwrap();
    stack.idle(0.5);
    let h = stack.last_health();
    assert!(
        h.detail.as_str().contains("device lost"),
        "{}",
        h.detail.as_str()
    );
    assert!(h.flags & (1 << 6) != 0);
    assert!(stack.states.last().unwrap().servo_ok_mask == 0);
    // Plugged back (udev points the same name at the new device).
    let e2 = emu();
    std::os::unix::fs::symlink(e2.device_path(), &link).unwrap();
    let t = std::time::Instant::now();
    while t.elapsed() < Duration::from_secs(5)
        && stack
            .states
            .last()
            .is_none_or(|s| s.servo_ok_mask != 0b1111)
    {
        stack.idle(0.02);
    }
    let back = t.elapsed();
    assert_eq!(stack.states.last().unwrap().servo_ok_mask, 0b1111);
    assert!(e2.torque_enabled().iter().all(|&x| x));
    eprintln!("reopened {back:?} after the device came back");
    // Gone for good: the driver exits non-zero and says why.
    let lost = std::time::Instant::now();
    drop(e2);
    std::fs::remove_file(&link).unwrap();
    let (status, err) = driver.wait_output(Duration::from_secs(15)).expect("exits");
    let after = lost.elapsed();
    assert!(!status.success());
    assert!(err.contains("gone for"), "{err}");
    assert!(
        after >= Duration::from_secs(2) && after < Duration::from_secs(6),
        "{after:?}"
    );
    eprintln!("exited {after:?} after the device went away");
}

/// Gaps between consecutive times, s.
fn gaps(t: &[std::time::Instant]) -> Vec<f64> {
    t.windows(2)
        .map(|w| w[1].duration_since(w[0]).as_secs_f64())
        .collect()
}

#[test]
fn goals_are_written_on_each_reference_and_held_at_the_bus_rate_when_references_stop() {
    let e = emu();
    let p = unique_prefix("dxl-on-ref");
    let mut stack = Stack::new(&p);
    let mut sets = sets("dynamixel", e.device_path());
    sets.push("arm.bus.rate_hz=50".into());
    let _driver = DriverProcess::spawn(&p, &sets);
    stack.wait_first_state(Duration::from_secs(30));
    stack.idle(0.2);
    // References at 200 Hz, states read at 50 Hz: the writes follow the
    // references, not the 50 Hz cycle.
    let before = e.goal_write_times().len();
    stack.stream([0.0, 0.1, 0.0, 0.0], 200.0, 1.0);
    let streamed = e.goal_write_times().len() - before;
    let sent = stack.sent.len();
    assert!(
        streamed * 10 >= sent * 7,
        "{streamed} goal writes for {sent} references"
    );
    // Every write of a reference has its hop.
    assert!(
        stack.traces.len() * 10 >= sent * 7,
        "{} hops",
        stack.traces.len()
    );
    // Stopped: the goals hold, written by the 50 Hz cycle, and the joint
    // states keep coming at that rate.
    stack.idle(0.3);
    let held_from = e.goal_write_times().len();
    let n0 = stack.states.len();
    let goals = e.goals();
    stack.idle(1.0);
    let held = e.goal_write_times().len() - held_from;
    assert!(
        (35..=65).contains(&held),
        "{held} writes in 1 s of hold at 50 Hz"
    );
    let states = stack.states.len() - n0;
    assert!((35..=65).contains(&states), "{states} joint states in 1 s");
    assert_eq!(e.goals(), goals, "the held goals do not move");
    assert!(
        stack
            .last_health()
            .detail
            .as_str()
            .contains("stale refs: holding")
    );
}

#[test]
fn goal_writes_keep_the_spacing_the_baud_rate_allows() {
    let e = emu();
    let p = unique_prefix("dxl-spacing");
    let mut stack = Stack::new(&p);
    // At 115200 baud, four servos and the airframe's gripper servo: a Sync
    // Write takes 3.39 ms and a state read 11.2 ms on the wire (the
    // gripper's Read 3.04 ms of it); read at 30 Hz, the writes may take
    // 16.4 % of the bus: at most 48 a second, 20.6 ms apart.
    let mut sets = sets("dynamixel", e.device_path());
    sets.push("arm.bus.baud=115200".into());
    sets.push("arm.bus.rate_hz=30".into());
    let airframe = uam_config::Airframe::paper_with(&sets).unwrap();
    let (_, spacing) = uam_arm_driver::bus_timing(&airframe).unwrap();
    assert!(
        (spacing.as_secs_f64() - 0.02063).abs() < 2e-4,
        "{spacing:?}"
    );
    let _driver = DriverProcess::spawn(&p, &sets);
    stack.wait_first_state(Duration::from_secs(30));
    stack.idle(0.2);
    let before = e.goal_write_times().len();
    // References at 500 Hz, far faster than the bus allows.
    stack.stream([0.0, 0.2, 0.0, 0.0], 500.0, 1.0);
    let times = e.goal_write_times()[before..].to_vec();
    let g = gaps(&times);
    let n = times.len();
    // Not one write per reference (500), but about one per spacing (48);
    // the emulator's reading thread may see two writes closer than they
    // were sent, never by much.
    assert!((24..=50).contains(&n), "{n} goal writes in 1 s");
    let mut sorted = g.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    assert!(
        median >= spacing.as_secs_f64() * 0.95,
        "median gap {median} s, spacing {spacing:?}"
    );
    assert!(
        sorted[0] >= spacing.as_secs_f64() * 0.5,
        "smallest gap {} s",
        sorted[0]
    );
    // The latest reference still goes out: the joint moved with the rates.
    let last = stack.states.last().unwrap();
    assert!(last.goal_rad[1] > 0.1 + 0.15, "{}", last.goal_rad[1]);
}
