//! The driver binary on CubeMars AK motors in MIT mode through an SLCAN
//! adapter: emulated adapter and motors on a pseudo-terminal in this process.

mod common;

use std::time::Duration;

use common::{
    BeforeStop, DriverProcess, Stack, faults_reported, follow_hold_trace, sets,
    stop_releases_only_when_disarmed,
};
use uam_servo_emu::{AkEmuConfig, EmulatedAkMotors, Faults};
use uam_test_support::unique_prefix;

/// The 16-bit position field over ±12.5 rad, plus the lag at rest.
const POS_TOL: f64 = 0.004;

fn emu() -> EmulatedAkMotors {
    EmulatedAkMotors::spawn(AkEmuConfig {
        initial_positions_rad: vec![0.0, 0.1, 0.2, 0.4],
        ..AkEmuConfig::default()
    })
    .unwrap()
}

#[test]
fn joints_follow_hold_when_stale_and_hop_traces_follow_writes() {
    let e = emu();
    follow_hold_trace(&e, "ak-slcan", &unique_prefix("ak-follow"), POS_TOL);
}

#[test]
fn silent_motor_and_corruption_are_reported_and_the_others_keep_going() {
    let e = emu();
    faults_reported(&e, "ak-slcan", &unique_prefix("ak-faults"), true);
}

#[test]
fn a_stop_without_a_disarmed_autopilot_stays_in_mit_mode() {
    let e = emu();
    stop_releases_only_when_disarmed(
        &e,
        "ak-slcan",
        &unique_prefix("ak-hold"),
        BeforeStop::Silent,
    );
}

#[test]
fn a_stop_after_the_autopilot_reports_disarmed_exits_mit_mode() {
    let e = emu();
    stop_releases_only_when_disarmed(
        &e,
        "ak-slcan",
        &unique_prefix("ak-disarmed"),
        BeforeStop::OnGround,
    );
}

#[test]
fn a_stop_after_a_forged_disarm_in_the_air_stays_in_mit_mode() {
    let e = emu();
    stop_releases_only_when_disarmed(
        &e,
        "ak-slcan",
        &unique_prefix("ak-forged"),
        BeforeStop::DisarmedInAir,
    );
}

#[test]
fn a_stop_after_a_stale_disarmed_heartbeat_stays_in_mit_mode() {
    let e = emu();
    stop_releases_only_when_disarmed(
        &e,
        "ak-slcan",
        &unique_prefix("ak-stale-hb"),
        BeforeStop::StaleHeartbeat,
    );
}

#[test]
fn a_reset_motor_is_brought_back_into_mit_mode_where_it_stands() {
    let e = emu();
    let p = unique_prefix("ak-reset");
    let mut stack = Stack::new(&p);
    let _driver = DriverProcess::spawn(&p, &sets("ak-slcan", e.device_path()));
    stack.wait_first_state(Duration::from_secs(30));
    stack.idle(0.2);
    // A power cycle: silent while it boots, then out of MIT mode, limp,
    // and sagged by 0.1 rad.
    e.set_fault(3, Faults::silent());
    stack.idle(0.3);
    e.reset(3);
    let sagged = e.positions()[2] - 0.1;
    e.set_position(3, sagged);
    e.set_fault(3, Faults::none());
    let t = std::time::Instant::now();
    while !e.motor_mode()[2] && t.elapsed() < Duration::from_secs(5) {
        stack.idle(0.01);
    }
    assert!(e.motor_mode()[2], "not back in MIT mode");
    stack.idle(0.5);
    assert!(
        (e.positions()[2] - sagged).abs() < POS_TOL,
        "{:?}",
        e.positions()
    );
    let last = *stack.states.last().unwrap();
    assert!(
        (last.goal_rad[2] - sagged).abs() < POS_TOL,
        "{}",
        last.goal_rad[2]
    );
    assert_eq!(last.servo_ok_mask, 0b1111);
    let h = stack.last_health();
    assert!(
        h.detail.as_str().contains("re-enabled: ids [3]"),
        "{}",
        h.detail.as_str()
    );
}
