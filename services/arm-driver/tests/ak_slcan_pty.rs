//! The driver binary on CubeMars AK motors in MIT mode through an SLCAN
//! adapter: emulated adapter and motors on a pseudo-terminal in this process.

mod common;

use common::{faults_reported, follow_hold_trace, prefix};
use uam_servo_bus::emu::{AkEmuConfig, EmulatedAkMotors};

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
    follow_hold_trace(&e, "ak-slcan", &prefix("ak-follow"), POS_TOL);
}

#[test]
fn silent_motor_and_corruption_are_reported_and_the_others_keep_going() {
    let e = emu();
    faults_reported(&e, "ak-slcan", &prefix("ak-faults"), true);
}
