//! The driver binary on AK motors over SocketCAN `vcan0`, the emulated
//! motors on a second socket of the interface. Where the kernel has no
//! `vcan0` the test says so and returns.

mod common;

use common::{faults_reported, follow_hold_trace};
use uam_servo_bus::transport::SocketCanTransport;
use uam_servo_emu::{AkEmuConfig, EmulatedAkMotors};
use uam_test_support::unique_prefix;

fn emu() -> Option<EmulatedAkMotors> {
    let t = SocketCanTransport::open("vcan0").ok()?;
    let cfg = AkEmuConfig {
        initial_positions_rad: vec![0.0, 0.1, 0.2, 0.4],
        ..AkEmuConfig::default()
    };
    Some(EmulatedAkMotors::spawn_on_can(t, "vcan0", cfg).unwrap())
}

#[test]
fn driver_over_vcan0() {
    let Some(e) = emu() else {
        println!("skipped: no vcan0");
        return;
    };
    follow_hold_trace(&e, "ak-socketcan", &unique_prefix("vcan-follow"), 0.004);
    drop(e);
    let Some(e) = emu() else {
        println!("skipped: no vcan0");
        return;
    };
    // CAN frames carry no byte stream to corrupt: only the silent motor applies.
    faults_reported(&e, "ak-socketcan", &unique_prefix("vcan-faults"), false);
}
