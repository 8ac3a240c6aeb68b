//! The driver binary on a Dynamixel Protocol 2.0 bus: emulated X-series
//! servos on a pseudo-terminal in this process.

mod common;

use std::time::Duration;

use common::{DriverProcess, Stack, faults_reported, follow_hold_trace, prefix, sets};
use uam_servo_bus::emu::{DynamixelEmuConfig, EmulatedDynamixelBus, Faults};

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
    follow_hold_trace(&e, "dynamixel", &prefix("dxl-follow"), POS_TOL);
}

#[test]
fn silent_servo_and_corruption_are_reported_and_the_others_keep_going() {
    let e = emu();
    faults_reported(&e, "dynamixel", &prefix("dxl-faults"), true);
}

#[test]
fn a_servo_silent_at_start_is_degraded_not_fatal() {
    let e = emu();
    e.set_fault(4, Faults::silent());
    let p = prefix("dxl-silent-start");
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
    assert!(driver.0.try_wait().unwrap().is_none());
}

#[test]
fn a_device_that_cannot_be_opened_is_a_clear_error() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_uam-arm-driver"))
        .args(["--ipc-prefix", &prefix("dxl-nodev")])
        .args(["--set", "arm.bus.device=/dev/no-such-arm-bus"])
        .env_remove("NOTIFY_SOCKET")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/dev/no-such-arm-bus"), "{err}");
}
