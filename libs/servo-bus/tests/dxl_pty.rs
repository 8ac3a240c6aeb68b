//! The Dynamixel bus client against the emulated X-series bus over a real
//! pseudo-terminal.

mod common;

use std::time::Duration;

use common::{policy, run};

use uam_servo_bus::Error;
use uam_servo_bus::bus::{DynamixelBus, DynamixelBusConfig, JointMapping, ServoBus};
use uam_servo_bus::transport::SerialConfig;
use uam_servo_emu::{DynamixelEmuConfig, EmulatedDynamixelBus, Faults};

const TICK: f64 = std::f64::consts::TAU / 4096.0;

fn setup(joints: Vec<JointMapping>) -> (EmulatedDynamixelBus, DynamixelBus) {
    let emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig::default()).unwrap();
    let cfg = DynamixelBusConfig {
        joints,
        policy: policy(),
        ..DynamixelBusConfig::default()
    };
    let bus = DynamixelBus::open(&SerialConfig::new(emu.device_path()), cfg).unwrap();
    (emu, bus)
}

#[test]
fn start_enables_torque_and_goals_are_followed() {
    let (emu, mut bus) = setup(uam_servo_bus::bus::default_joints(4));
    emu.set_position(2, 0.25);
    bus.start().unwrap();
    assert_eq!(emu.torque_enabled(), vec![true; 4]);
    let first = bus.read_states().unwrap();
    assert!(first.iter().all(|r| r.ok));
    assert!((first[1].position_rad - 0.25).abs() <= TICK);

    let goals = [0.3, -0.5, 0.8, -0.2];
    let cycles = run(&mut bus, &goals, 1.0);
    let last = cycles.last().unwrap();
    for (k, (r, g)) in last.iter().zip(goals).enumerate() {
        assert!(r.ok, "joint {k}");
        assert!(
            (r.position_rad - g).abs() < 2.0 * TICK,
            "joint {k}: {} vs {g}",
            r.position_rad
        );
        assert!(r.velocity_radps.abs() < 0.1);
    }
    for (p, g) in emu.positions().iter().zip(goals) {
        assert!((p - g).abs() < 2.0 * TICK);
    }
    // Somewhere on the way a joint moved at a measurable rate.
    assert!(cycles.iter().any(|c| c[2].velocity_radps > 1.0));
    let s = bus.stats();
    assert_eq!((s.crc_errors, s.status_errors, s.timeouts), (0, 0, 0));
    bus.stop().unwrap();
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(emu.torque_enabled(), vec![false; 4]);
}

#[test]
fn joint_mapping_is_applied_both_ways() {
    let joints = vec![
        JointMapping::new(1),
        JointMapping {
            servo_id: 2,
            offset_rad: 0.1,
            direction: -1.0,
            scale: 2.0,
        },
    ];
    let (emu, mut bus) = setup(joints);
    bus.start().unwrap();
    let cycles = run(&mut bus, &[0.2, 0.3], 0.8);
    let last = cycles.last().unwrap();
    // Servo 2 sits at 0.1 − 2·0.3 = −0.5 rad; the joint reads 0.3 again.
    assert!((emu.positions()[1] + 0.5).abs() < 2.0 * TICK);
    assert!((last[1].position_rad - 0.3).abs() < 2.0 * TICK);
    assert!((last[0].position_rad - 0.2).abs() < 2.0 * TICK);
}

#[test]
fn silent_servo_is_flagged_while_others_keep_going() {
    let (emu, mut bus) = setup(uam_servo_bus::bus::default_joints(4));
    bus.start().unwrap();
    run(&mut bus, &[0.0; 4], 0.1);
    emu.set_fault(3, Faults::silent());
    let goals = [0.4, 0.4, 0.4, 0.4];
    let cycles = run(&mut bus, &goals, 1.0);
    let s = bus.stats();
    assert!(s.servos[2].silent);
    assert!(
        s.servos
            .iter()
            .enumerate()
            .all(|(i, v)| i == 2 || !v.silent)
    );
    assert!(s.timeouts >= 3);
    let last = cycles.last().unwrap();
    assert!(!last[2].ok);
    for k in [0, 1, 3] {
        assert!(
            last[k].ok && (last[k].position_rad - 0.4).abs() < 2.0 * TICK,
            "joint {k}"
        );
    }
    // The silent servo did not move: it was disconnected.
    assert!(emu.positions()[2].abs() < 1e-9);
    // Back on the bus: the next probe clears the flag.
    emu.set_fault(3, Faults::none());
    let cycles = run(&mut bus, &goals, 0.8);
    assert!(!bus.stats().servos[2].silent);
    assert!(cycles.last().unwrap()[2].ok);
}

#[test]
fn crc_corruption_and_garbage_are_counted_and_survived() {
    let (emu, mut bus) = setup(uam_servo_bus::bus::default_joints(4));
    bus.start().unwrap();
    emu.set_fault(1, Faults::corrupt_every(3));
    emu.set_fault(
        2,
        Faults {
            garbage_every: 2,
            garbage_len: 24,
            ..Faults::none()
        },
    );
    let goals = [-0.3, 0.6, 0.1, 0.2];
    let cycles = run(&mut bus, &goals, 1.0);
    let s = bus.stats();
    let e = emu.counters();
    assert!(e.corrupted > 5 && e.garbage_bursts > 5, "{e:?}");
    assert!(s.crc_errors > 5, "{s:?}");
    assert!(s.garbage_bytes > 24 * 5, "{s:?}");
    assert!(s.retries > 5, "{s:?}");
    assert!(!s.any_silent());
    // Retries within the cycle keep every joint measured almost always.
    let ok = cycles.iter().flatten().filter(|r| r.ok).count();
    assert!(
        ok * 100 >= cycles.len() * 4 * 95,
        "{ok} of {}",
        cycles.len() * 4
    );
    for (r, g) in cycles.last().unwrap().iter().zip(goals) {
        assert!((r.position_rad - g).abs() < 2.0 * TICK);
    }
}

#[test]
fn start_fails_when_no_servo_answers() {
    let (emu, mut bus) = setup(uam_servo_bus::bus::default_joints(2));
    emu.set_fault(1, Faults::silent());
    emu.set_fault(2, Faults::silent());
    assert!(matches!(bus.start(), Err(Error::NoServo(_))));
    assert!(bus.stats().servos.iter().all(|s| s.silent));
}

#[test]
fn bad_goals_never_reach_the_servos() {
    let (emu, mut bus) = setup(uam_servo_bus::bus::default_joints(4));
    bus.start().unwrap();
    assert!(matches!(
        bus.write_goals(&[0.0, f64::NAN, 0.0, 0.0]),
        Err(Error::NonFinite(_))
    ));
    assert!(matches!(
        bus.write_goals(&[0.0; 3]),
        Err(Error::Count { .. })
    ));
    bus.read_states().unwrap();
    assert_eq!(emu.goals(), vec![0.0; 4]);
    // Start: read position, write goal, torque on per servo; then one read.
    assert_eq!(emu.counters().requests, 4 * 3 + 1);
}

#[test]
fn late_replies_are_not_taken_for_fresh_ones() {
    // At 9600 baud a Sync Read and its answer take 35 ms on the wire.
    let emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig {
        ids: vec![1],
        wire_baud: Some(9600),
        ..DynamixelEmuConfig::default()
    })
    .unwrap();
    let mut policy = policy();
    policy.reply_timeout = Duration::from_millis(5);
    policy.retries = 0;
    let cfg = DynamixelBusConfig {
        joints: uam_servo_bus::bus::default_joints(1),
        policy,
        ..DynamixelBusConfig::default()
    };
    let mut bus = DynamixelBus::open(&SerialConfig::new(emu.device_path()), cfg).unwrap();
    for _ in 0..4 {
        let r = bus.read_states().unwrap();
        assert!(!r[0].ok, "a late reply was accepted as this cycle's");
        std::thread::sleep(Duration::from_millis(60));
    }
    assert!(emu.counters().replies >= 3);
}

#[test]
fn open_bus_gives_a_working_trait_object() {
    let emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig::default()).unwrap();
    let spec = uam_servo_bus::BusSpec::Dynamixel {
        serial: SerialConfig::new(emu.device_path()),
        config: DynamixelBusConfig {
            policy: policy(),
            ..DynamixelBusConfig::default()
        },
    };
    let mut bus = uam_servo_bus::open_bus(&spec).unwrap();
    bus.start().unwrap();
    assert_eq!(bus.joint_count(), 4);
    let cycles = run(bus.as_mut(), &[0.1; 4], 0.5);
    assert!(
        cycles
            .last()
            .unwrap()
            .iter()
            .all(|r| r.ok && (r.position_rad - 0.1).abs() < 2.0 * TICK)
    );
    let missing = uam_servo_bus::BusSpec::AkSocketCan {
        iface: "nonexistent-can9".into(),
        config: uam_servo_bus::AkBusConfig::default(),
    };
    assert!(uam_servo_bus::open_bus(&missing).is_err());
}

#[test]
fn external_clock_moves_only_when_stepped() {
    let emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig {
        clock: uam_servo_emu::Clock::External,
        ..DynamixelEmuConfig::default()
    })
    .unwrap();
    let cfg = DynamixelBusConfig {
        policy: policy(),
        ..DynamixelBusConfig::default()
    };
    let mut bus = DynamixelBus::open(&SerialConfig::new(emu.device_path()), cfg).unwrap();
    bus.start().unwrap();
    run(&mut bus, &[0.5; 4], 0.2);
    assert_eq!(emu.positions(), vec![0.0; 4]);
    assert!((emu.goals()[0] - 0.5).abs() < TICK);
    for _ in 0..100 {
        emu.step(0.01);
    }
    let r = bus.read_states().unwrap();
    assert!(
        r.iter()
            .all(|x| x.ok && (x.position_rad - 0.5).abs() < 2.0 * TICK)
    );
}

#[test]
fn start_sets_each_goal_to_the_present_position_before_torque_on() {
    let (emu, mut bus) = setup(uam_servo_bus::bus::default_joints(4));
    // A previous run left goals elsewhere in the servos' tables, with
    // torque off: enabling torque before writing the goal would make them
    // jump there.
    bus.start().unwrap();
    bus.stop().unwrap();
    bus.write_goals(&[0.4, -0.3, 0.2, 0.1]).unwrap();
    // Sync Writes have no answer: give the emulator time to take them.
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(emu.torque_enabled(), vec![false; 4]);
    assert!((emu.goals()[0] - 0.4).abs() <= TICK);
    drop(bus);
    let before = emu.positions();
    let cfg = DynamixelBusConfig {
        policy: policy(),
        ..DynamixelBusConfig::default()
    };
    let mut bus = DynamixelBus::open(&SerialConfig::new(emu.device_path()), cfg).unwrap();
    bus.start().unwrap();
    assert_eq!(emu.torque_enabled(), vec![true; 4]);
    std::thread::sleep(Duration::from_millis(100));
    for (a, b) in before.iter().zip(emu.positions()) {
        assert!((a - b).abs() <= TICK, "{a} -> {b}");
    }
    for (g, p) in emu.goals().iter().zip(&before) {
        assert!((g - p).abs() <= TICK);
    }
}

#[test]
fn torque_and_hardware_error_are_read_back() {
    let (emu, mut bus) = setup(uam_servo_bus::bus::default_joints(4));
    bus.start().unwrap();
    let c = bus.check_servo(1).unwrap();
    assert!(c.answered && c.powered && c.hardware_error == 0);
    // Reboot: torque off, no error; power_up brings it back in place.
    emu.reboot(2);
    emu.set_position(2, 0.3);
    let c = bus.check_servo(1).unwrap();
    assert!(c.answered && !c.powered && c.hardware_error == 0, "{c:?}");
    let q = bus.power_up(1).unwrap().unwrap();
    assert!((q - 0.3).abs() <= TICK);
    assert!(emu.torque_enabled()[1]);
    assert!((emu.goals()[1] - 0.3).abs() <= TICK);
    // A hardware error: shutdown, the alert bit in every status packet,
    // and torque stays off whatever is written.
    emu.set_hardware_error(3, 0x20);
    let c = bus.check_servo(2).unwrap();
    assert!(
        c.answered && !c.powered && c.hardware_error == 0x20,
        "{c:?}"
    );
    assert!(bus.stats().servos[2].hardware_alert);
    assert_eq!(bus.stats().servos[2].hardware_error, 0x20);
    bus.power_up(2).unwrap();
    assert!(!emu.torque_enabled()[2]);
    // A silent servo answers no check.
    emu.set_fault(4, Faults::silent());
    assert!(!bus.check_servo(3).unwrap().answered);
}

#[test]
fn a_port_opened_exclusively_refuses_a_second_opener() {
    let (emu, _bus) = setup(uam_servo_bus::bus::default_joints(1));
    match DynamixelBus::open(
        &SerialConfig::new(emu.device_path()),
        DynamixelBusConfig::default(),
    ) {
        Err(Error::Busy(p)) => assert_eq!(p, emu.device_path()),
        other => panic!("{other:?}"),
    }
    let shared = SerialConfig {
        exclusive: false,
        ..SerialConfig::new(emu.device_path())
    };
    // Shared openers still collide with the exclusive holder's flock.
    assert!(DynamixelBus::open(&shared, DynamixelBusConfig::default()).is_err());
}

/// The paper airframe's gripper: an XM430 on id 5, 0 open, 1.2 rad closed,
/// 300 mA.
fn gripper() -> uam_servo_bus::GripperConfig {
    uam_servo_bus::GripperConfig {
        servo_id: 5,
        open_rad: 0.0,
        closed_rad: 1.2,
        current_limit_ma: 300.0,
        hold_margin_rad: 0.05,
        hold_current_fraction: 0.8,
        current_unit_ma: uam_servo_bus::dynamixel::table::CURRENT_UNIT_MA_XM430,
    }
}

/// 100 Hz cycles of goals, states and the gripper for `secs`; the last
/// gripper reading.
fn run_with_gripper(bus: &mut DynamixelBus, secs: f64) -> uam_servo_bus::GripperReading {
    let end = std::time::Instant::now() + Duration::from_secs_f64(secs);
    let mut last = uam_servo_bus::GripperReading::default();
    while std::time::Instant::now() < end {
        bus.write_goals(&[0.0, 0.0]).unwrap();
        bus.read_states().unwrap();
        last = bus.read_gripper().unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    last
}

#[test]
fn the_gripper_is_put_in_mode_5_with_its_limit_closes_on_its_goal_and_holds_at_the_limit() {
    use uam_servo_bus::dynamixel::table;
    let emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig {
        ids: vec![1, 2, 5],
        initial_positions_rad: vec![0.0, 0.0, 0.1],
        ..DynamixelEmuConfig::default()
    })
    .unwrap();
    let cfg = DynamixelBusConfig {
        joints: uam_servo_bus::bus::default_joints(2),
        policy: policy(),
        gripper: Some(gripper()),
        ..DynamixelBusConfig::default()
    };
    let mut bus = DynamixelBus::open(&SerialConfig::new(emu.device_path()), cfg).unwrap();
    // Position control as shipped: the mode is written with torque off.
    assert_eq!(emu.read_register(5, table::OPERATING_MODE, 1).unwrap(), [3]);
    bus.start().unwrap();
    assert_eq!(
        emu.read_register(5, table::OPERATING_MODE, 1).unwrap(),
        [table::MODE_CURRENT_BASED_POSITION]
    );
    // 300 mA / 2.69 mA = 112 units.
    assert_eq!(
        emu.read_register(5, table::GOAL_CURRENT, 2).unwrap(),
        112i16.to_le_bytes()
    );
    assert_eq!(emu.torque_enabled(), vec![true; 3]);
    // Its goal is where it stands, never open by default.
    assert!((emu.goals()[2] - 0.1).abs() <= TICK);
    let r = run_with_gripper(&mut bus, 0.2);
    assert!(r.ok && (r.position_rad - 0.1).abs() <= 2.0 * TICK, "{r:?}");
    assert!((emu.positions()[2] - 0.1).abs() <= 2.0 * TICK);

    // Closed on an object at 0.6 rad: it stops there at the current limit.
    emu.set_jaw_block(5, Some(0.6));
    bus.set_gripper_goal(gripper().closed_rad).unwrap();
    let r = run_with_gripper(&mut bus, 1.0);
    assert!((emu.goals()[2] - 1.2).abs() <= TICK, "{:?}", emu.goals());
    assert!(r.ok && (r.position_rad - 0.6).abs() <= 2.0 * TICK, "{r:?}");
    assert!((r.current_ma - 112.0 * 2.69).abs() < 1.0, "{r:?}");
    assert!(gripper().looks_held(&r), "{r:?}");

    // A restarted driver's bus keeps the goal of a powered gripper: the
    // grip is not loosened to where the jaws stand.
    drop(bus);
    let cfg = DynamixelBusConfig {
        joints: uam_servo_bus::bus::default_joints(2),
        policy: policy(),
        gripper: Some(gripper()),
        ..DynamixelBusConfig::default()
    };
    let mut bus = DynamixelBus::open(&SerialConfig::new(emu.device_path()), cfg).unwrap();
    bus.start().unwrap();
    let r = run_with_gripper(&mut bus, 0.3);
    assert!((emu.goals()[2] - 1.2).abs() <= TICK, "{:?}", emu.goals());
    assert!(gripper().looks_held(&r), "{r:?}");

    // Nothing between the jaws: it closes fully and draws no current at rest.
    emu.set_jaw_block(5, None);
    let r = run_with_gripper(&mut bus, 1.0);
    assert!((r.position_rad - 1.2).abs() <= 2.0 * TICK, "{r:?}");
    assert!(!gripper().looks_held(&r), "{r:?}");
}

#[test]
fn a_missing_gripper_does_not_hold_up_the_joints() {
    let emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig {
        ids: vec![1, 2],
        ..DynamixelEmuConfig::default()
    })
    .unwrap();
    let cfg = DynamixelBusConfig {
        joints: uam_servo_bus::bus::default_joints(2),
        policy: policy(),
        gripper: Some(gripper()),
        ..DynamixelBusConfig::default()
    };
    let mut bus = DynamixelBus::open(&SerialConfig::new(emu.device_path()), cfg).unwrap();
    bus.start().unwrap();
    let before = emu.counters().requests;
    // 200 reads: one probe, one request without retry, every 100.
    for _ in 0..200 {
        assert!(!bus.read_gripper().unwrap().ok);
    }
    assert_eq!(emu.counters().requests - before, 2);
    let r = bus.read_states().unwrap();
    assert!(r.iter().all(|r| r.ok));
}
