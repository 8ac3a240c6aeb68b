use super::*;
use uam_config::Airframe;
use uam_servo_bus::{BusSpec, open_bus};
use uam_servo_emu::{Clock, DynamixelEmuConfig, EmulatedDynamixelBus, Faults};

const MS: u64 = 1_000_000;

fn setup(initial: Vec<f64>) -> (EmulatedDynamixelBus, ArmDriver) {
    // The paper airframe's joints 1..=4 and its gripper servo, id 5.
    let emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig {
        ids: vec![1, 2, 3, 4, 5],
        initial_positions_rad: initial,
        clock: Clock::External,
        ..DynamixelEmuConfig::default()
    })
    .unwrap();
    let mut a = Airframe::paper();
    a.arm.bus.device = emu.device_path().to_string();
    a.arm.bus.timeout_ms = 20.0;
    let spec = crate::bus_spec(&a).unwrap();
    assert!(matches!(spec, BusSpec::Dynamixel { .. }));
    let d = ArmDriver::start(
        open_bus(&spec).unwrap(),
        crate::core_config(&a).unwrap(),
        100.0,
    )
    .unwrap();
    (emu, d)
}

fn reference(stamp: u64, seq: u64, q: [f64; 4]) -> JointVelocityRef {
    let mut r = JointVelocityRef {
        count: 4,
        ..Default::default()
    };
    r.qdot_radps[..4].copy_from_slice(&q);
    r.header.seq = seq;
    r.header.stamp_ns = stamp;
    r.header.trace = trace::start(7, NodeId::Planner, 100, 200);
    r
}

#[test]
fn goals_start_at_the_measured_joints_and_integrate_fresh_references() {
    let (emu, mut d) = setup(vec![0.0, 0.2, -0.1, 0.05]);
    let g = d.goals().to_vec();
    assert!((g[1] - 0.2).abs() < 0.01 && (g[2] + 0.1).abs() < 0.01);
    d.on_reference(&reference(1000 * MS, 3, [0.1, 0.3, -0.2, 1.0]), 555)
        .unwrap();
    let out = d.cycle(1000 * MS);
    assert_eq!(out.status, RefStatus::Fresh);
    let hop = out.hop.unwrap();
    assert_eq!(hop.ref_seq, 3);
    assert_eq!(hop.sink, NodeId::ArmDriver as u64);
    let hops = hop.header.trace.hops();
    assert_eq!(hops.len(), 2);
    assert_eq!(hops[1].node_id, NodeId::ArmDriver as u64);
    assert_eq!(hops[1].recv_ns, 555);
    assert_eq!(hops[1].send_ns, hop.wire_ns);
    assert_eq!(out.state.header.trace.trace_id, 7);
    assert_eq!(out.state.count, 4);
    assert_eq!(out.state.servo_ok_mask, 0b1111);
    // Later cycles use the same reference but send no further hop trace.
    for k in 1..=10 {
        emu.step(0.01);
        let out = d.cycle(1000 * MS + k * 10 * MS);
        assert!(out.hop.is_none());
        let own = out.state.header.trace.hops();
        assert_eq!(own.len(), 1);
        assert_eq!(own[0].node_id, NodeId::ArmDriver as u64);
    }
    // 0.1 s from the first (one-period) step: q1 locked, q4 capped at 0.15.
    let g = d.goals();
    assert_eq!(g[0], 0.0);
    assert!((g[1] - (0.2 + 0.3 * 0.11)).abs() < 0.01, "{g:?}");
    assert!((g[2] - (-0.1 - 0.2 * 0.11)).abs() < 0.01, "{g:?}");
    assert!((g[3] - (0.05 + 0.15 * 0.11)).abs() < 0.01, "{g:?}");
    assert_eq!(d.health().state, ServiceState::Ok);
}

#[test]
fn stale_references_hold_and_say_so() {
    let (_emu, mut d) = setup(vec![0.0, 0.1, 0.0, 0.0]);
    d.on_reference(&reference(0, 0, [0.0, 0.45, 0.0, 0.0]), 1)
        .unwrap();
    d.cycle(0);
    d.cycle(50 * MS);
    let held = d.goals().to_vec();
    for k in 0..5 {
        let out = d.cycle(200 * MS + k * 10 * MS);
        assert_eq!(out.status, RefStatus::Stale);
    }
    assert_eq!(d.goals(), &held[..]);
    let h = d.health();
    assert_eq!(h.state, ServiceState::Degraded);
    assert!(h.detail.contains("stale refs: holding"), "{}", h.detail);
    assert_eq!(h.counters.stale_steps, 5);
    assert_ne!(h.flags & flag::STALE, 0);
}

#[test]
fn bad_references_are_rejected_and_counted() {
    let (_emu, mut d) = setup(vec![]);
    assert!(
        d.on_reference(&reference(0, 0, [0.0, f64::NAN, 0.0, 0.0]), 1)
            .is_err()
    );
    let mut r = reference(0, 1, [0.0; 4]);
    r.count = 3;
    assert!(d.on_reference(&r, 1).is_err());
    r.count = 1 << 40;
    assert!(d.on_reference(&r, 1).is_err());
    d.cycle(0);
    assert_eq!(d.health().counters.rejected_refs, 3);
    assert_eq!(d.health().flags & flag::NO_REFERENCE, flag::NO_REFERENCE);
}

#[test]
fn a_silent_servo_is_reported_and_the_others_keep_going() {
    let (emu, mut d) = setup(vec![]);
    emu.set_fault(3, Faults::silent());
    d.on_gripper(&GripperCmd {
        close: 1,
        ..Default::default()
    });
    let mut last = None;
    for k in 0..20 {
        d.on_reference(&reference(k * 10 * MS, k, [0.0, 0.2, 0.2, 0.1]), 1)
            .unwrap();
        emu.step(0.01);
        last = Some(d.cycle(k * 10 * MS));
    }
    let s = last.unwrap().state;
    assert_eq!(s.servo_ok_mask, 0b1011);
    assert_eq!(s.gripper_closed, 1);
    let h = d.health();
    assert_eq!(h.state, ServiceState::Degraded);
    assert_eq!(h.counters.silent_mask, 0b0100);
    assert!(h.counters.timeouts >= 3);
    assert!(h.detail.contains("[3]"), "{}", h.detail);
    // The others followed their goals.
    assert!(emu.positions()[1] > 0.01 && emu.positions()[3] > 0.005);
}

#[test]
fn goals_rounded_to_ticks_stay_inside_the_limits() {
    // q2's limit 1.25 rad lies between two ticks (814.87 ticks from zero):
    // the nearest tick would be 0.19 mrad beyond it. Driven into the limit,
    // neither the goal nor the servo's measured position passes it.
    let (emu, mut d) = setup(vec![0.0, 1.2, -0.9, -0.45]);
    let mut t = 1000 * MS;
    let mut max_excess = f64::NEG_INFINITY;
    for k in 0..200u64 {
        d.on_reference(&reference(t, k, [0.0, 0.45, -0.3, -0.15]), t)
            .unwrap();
        let out = d.cycle(t);
        emu.step(0.01);
        t += 10 * MS;
        let a = Airframe::paper();
        for (q, j) in out.state.q_rad[..4].iter().zip(&a.arm.joints) {
            max_excess = max_excess.max(q - j.limit_rad[1]).max(j.limit_rad[0] - q);
        }
    }
    assert!(
        max_excess <= 1e-12,
        "a joint passed its limit by {max_excess} rad"
    );
    // And it did reach the limits (within a tick).
    let g = d.goals();
    assert!(
        (g[1] - 1.25).abs() < 2e-3 && (g[2] + 1.0).abs() < 2e-3,
        "{g:?}"
    );
}

#[test]
fn a_reference_is_written_at_once_and_the_next_cycle_only_reads() {
    let (emu, mut d) = setup(vec![0.0, 0.2, 0.0, 0.0]);
    let w0 = emu.goal_write_times().len();
    d.on_reference(&reference(1000 * MS, 4, [0.0, 0.3, 0.0, 0.0]), 555)
        .unwrap();
    let hop = d.write_reference(1000 * MS).expect("written");
    assert_eq!(hop.ref_seq, 4);
    assert_eq!(hop.header.trace.hops()[1].send_ns, hop.wire_ns);
    // Nothing pending: no second write.
    assert!(d.write_reference(1001 * MS).is_none());
    std::thread::sleep(std::time::Duration::from_millis(20));
    assert_eq!(emu.goal_write_times().len(), w0 + 1);
    // The cycle after it reads, without writing, and its state carries
    // the reference's trace.
    let out = d.cycle(1005 * MS);
    assert!(out.hop.is_none());
    assert_eq!(out.state.header.trace.trace_id, 7);
    std::thread::sleep(std::time::Duration::from_millis(20));
    assert_eq!(emu.goal_write_times().len(), w0 + 1);
    // The cycle after that writes again (the reference still in force).
    let out = d.cycle(1015 * MS);
    assert_eq!(out.state.header.trace.hops().len(), 1);
    std::thread::sleep(std::time::Duration::from_millis(20));
    assert_eq!(emu.goal_write_times().len(), w0 + 2);
    assert!((d.goals()[1] - (0.2 + 0.3 * (0.01 + 0.015))).abs() < 0.01);
}

#[test]
fn stale_and_future_references_are_not_written() {
    let (emu, mut d) = setup(vec![0.0, 0.2, 0.0, 0.0]);
    let held = d.goals().to_vec();
    let w0 = emu.goal_write_times().len();
    // Stamped 0.5 s ago, and 0.5 s ahead: both beyond the 100 ms timeout.
    for stamp in [500 * MS, 1500 * MS] {
        d.on_reference(&reference(stamp, 1, [0.0, 0.45, 0.0, 0.0]), 1)
            .unwrap();
        assert!(d.write_reference(1000 * MS).is_none());
    }
    std::thread::sleep(std::time::Duration::from_millis(20));
    assert_eq!(emu.goal_write_times().len(), w0);
    assert_eq!(d.goals(), &held[..]);
    // The cycle holds them on the bus.
    let out = d.cycle(1010 * MS);
    assert_eq!(out.status, RefStatus::Stale);
    assert!(out.hop.is_none());
    assert_eq!(d.goals(), &held[..]);
}

#[test]
fn writes_closer_than_the_spacing_wait_for_it() {
    let (emu, mut d) = setup(vec![0.0, 0.2, 0.0, 0.0]);
    d.set_write_spacing(std::time::Duration::from_millis(15));
    let w0 = emu.goal_write_times().len();
    for k in 0..5 {
        d.on_reference(&reference(1000 * MS + k * MS, k, [0.0, 0.1, 0.0, 0.0]), 1)
            .unwrap();
        assert!(d.write_reference(1000 * MS + k * MS).is_some());
    }
    std::thread::sleep(std::time::Duration::from_millis(20));
    let t = emu.goal_write_times();
    assert_eq!(t.len(), w0 + 5);
    for w in t[w0..].windows(2) {
        let gap = w[1].duration_since(w[0]);
        assert!(gap >= std::time::Duration::from_millis(10), "{gap:?}");
    }
    assert_eq!(d.write_counts(), (5, 4));
}
