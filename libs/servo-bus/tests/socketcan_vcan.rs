//! The AK bus over SocketCAN on `vcan0`, against emulated motors on a
//! second socket of the same interface. Where the kernel has no `vcan0`
//! the test says so and returns.

mod common;

use common::{policy, run};
use uam_servo_bus::bus::{AkBus, AkBusConfig, ServoBus};
use uam_servo_bus::transport::SocketCanTransport;
use uam_servo_emu::{AkEmuConfig, EmulatedAkMotors, Faults};

#[test]
fn ak_bus_over_vcan0() {
    let (host, motors) = match (
        SocketCanTransport::open("vcan0"),
        SocketCanTransport::open("vcan0"),
    ) {
        (Ok(h), Ok(m)) => (h, m),
        _ => {
            println!("skipped: no vcan0");
            return;
        }
    };
    // Ids 0x21.. keep clear of other traffic a shared vcan0 may carry.
    let ids = vec![0x21, 0x22, 0x23, 0x24];
    let emu = EmulatedAkMotors::spawn_on_can(
        motors,
        "vcan0",
        AkEmuConfig {
            ids: ids.clone(),
            ..AkEmuConfig::default()
        },
    )
    .unwrap();
    let cfg = AkBusConfig {
        joints: ids
            .iter()
            .map(|&i| uam_servo_bus::JointMapping::new(i))
            .collect(),
        policy: policy(),
        ..AkBusConfig::default()
    };
    let mut bus = AkBus::new(host, cfg).unwrap();
    bus.start().unwrap();
    let goals = [0.2, -0.2, 0.5, -0.5];
    let cycles = run(&mut bus, &goals, 1.0);
    for (r, g) in cycles.last().unwrap().iter().zip(goals) {
        assert!(r.ok && (r.position_rad - g).abs() < 2e-3, "{r:?} vs {g}");
    }
    emu.set_fault(0x22, Faults::silent());
    let cycles = run(&mut bus, &goals, 0.5);
    assert!(bus.stats().servos[1].silent);
    assert!(cycles.last().unwrap()[0].ok);
}
