//! After warm-up, the driver's steady cycle performs no heap allocation:
//! a reference in, its goals written at once, the bus-rate cycle's read
//! and joint state out, over a Dynamixel bus on a pty.

use uam_arm_driver::ArmDriver;
use uam_config::Airframe;
use uam_msgs::{JointVelocityRef, NodeId};
use uam_runtime::trace;
use uam_servo_bus::open_bus;
use uam_servo_emu::{Clock, DynamixelEmuConfig, EmulatedDynamixelBus};
use uam_test_support::{CountingAlloc, count_allocations, counter_works};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

const MS: u64 = 1_000_000;

fn reference(stamp: u64, seq: u64) -> JointVelocityRef {
    let mut r = JointVelocityRef {
        count: 4,
        ..Default::default()
    };
    r.qdot_radps[..4].copy_from_slice(&[0.0, 0.05, -0.05, 0.02]);
    r.header.seq = seq;
    r.header.stamp_ns = stamp;
    r.header.trace = trace::start(seq, NodeId::Planner, 100, 200);
    r
}

#[test]
fn the_steady_cycle_allocates_nothing() {
    let emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig {
        clock: Clock::External,
        ..DynamixelEmuConfig::default()
    })
    .unwrap();
    let mut a = Airframe::paper();
    a.arm.bus.device = emu.device_path().to_string();
    a.arm.bus.timeout_ms = 50.0;
    let spec = uam_arm_driver::bus_spec(&a).unwrap();
    let mut d = ArmDriver::start(
        open_bus(&spec).unwrap(),
        uam_arm_driver::core_config(&a).unwrap(),
        100.0,
    )
    .unwrap();
    let mut step = |k: u64| {
        let now = 1000 * MS + k * 10 * MS;
        d.on_reference(&reference(now, k), now).unwrap();
        let hop = d.write_reference(now);
        let out = d.cycle(now + 2 * MS);
        std::hint::black_box((hop, out, d.health_key()));
    };
    // Warm-up: buffers grow to their size; every servo is checked once.
    for k in 0..50 {
        step(k);
    }
    let ((), n) = count_allocations(|| {
        for k in 50..150 {
            step(k);
        }
    });
    assert_eq!(n, 0, "{n} allocations in 100 cycles");
    // The counter does count: an allocation is seen.
    assert!(counter_works());
}
