//! The AK MIT-mode bus client over SLCAN against emulated AK motors behind
//! an emulated SLCAN adapter on a real pseudo-terminal (and, once, over an
//! in-memory CAN transport).

mod common;

use std::time::Duration;

use common::{mem_can_pair, policy, run};
use uam_servo_bus::bus::{AkBus, AkBusConfig, JointMapping, ServoBus, default_joints};
use uam_servo_bus::slcan::Bitrate;
use uam_servo_bus::transport::{SerialConfig, SlcanTransport};
use uam_servo_emu::{AkEmuConfig, EmulatedAkMotors, Faults};

/// Position code step of the AK80-9 (25 rad over 16 bits) plus the model's settling.
const TOL: f64 = 2e-3;

fn setup(joints: Vec<JointMapping>) -> (EmulatedAkMotors, AkBus<SlcanTransport>) {
    let emu = EmulatedAkMotors::spawn(AkEmuConfig::default()).unwrap();
    let t = SlcanTransport::open(&SerialConfig::new(emu.device_path()), Bitrate::M1).unwrap();
    let cfg = AkBusConfig {
        joints,
        policy: policy(),
        ..AkBusConfig::default()
    };
    (emu, AkBus::new(t, cfg).unwrap())
}

#[test]
fn adapter_opened_motors_enter_mode_and_follow_goals() {
    let (emu, mut bus) = setup(default_joints(4));
    assert_eq!(emu.adapter(), (true, Some(Bitrate::M1)));
    emu.set_position(4, -0.7);
    bus.start().unwrap();
    assert_eq!(emu.motor_mode(), vec![true; 4]);
    let first = bus.read_states().unwrap();
    assert!(first.iter().all(|r| r.ok));
    assert!((first[3].position_rad + 0.7).abs() < TOL);

    let goals = [0.5, -0.4, 1.2, 0.0];
    let cycles = run(&mut bus, &goals, 1.0);
    for (k, (r, g)) in cycles.last().unwrap().iter().zip(goals).enumerate() {
        assert!(
            r.ok && (r.position_rad - g).abs() < TOL,
            "joint {k}: {r:?} vs {g}"
        );
    }
    for (p, g) in emu.positions().iter().zip(goals) {
        assert!((p - g).abs() < TOL);
    }
    assert!(cycles.iter().any(|c| c[2].velocity_radps > 1.0));
    let s = bus.stats();
    assert_eq!(
        (s.malformed, s.adapter_errors, s.timeouts),
        (0, 0, 0),
        "{s:?}"
    );
    bus.stop().unwrap();
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(emu.motor_mode(), vec![false; 4]);
}

#[test]
fn mapping_and_feedforward() {
    let joints = vec![JointMapping {
        servo_id: 7,
        offset_rad: -0.2,
        direction: -1.0,
        scale: 1.5,
    }];
    let emu = EmulatedAkMotors::spawn(AkEmuConfig {
        ids: vec![7],
        ..AkEmuConfig::default()
    })
    .unwrap();
    let t = SlcanTransport::open(&SerialConfig::new(emu.device_path()), Bitrate::M1).unwrap();
    let cfg = AkBusConfig {
        joints,
        policy: policy(),
        ..AkBusConfig::default()
    };
    let mut bus = AkBus::new(t, cfg).unwrap();
    bus.start().unwrap();
    for _ in 0..80 {
        bus.write_commands(&[0.4], &[0.1]).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    let r = bus.read_states().unwrap();
    // Motor at −0.2 − 1.5·0.4 = −0.8 rad.
    assert!((emu.positions()[0] + 0.8).abs() < TOL);
    assert!((r[0].position_rad - 0.4).abs() < TOL);
}

#[test]
fn silent_motor_is_flagged_while_others_keep_going() {
    let (emu, mut bus) = setup(default_joints(4));
    bus.start().unwrap();
    emu.set_fault(2, Faults::silent());
    let goals = [0.3; 4];
    let cycles = run(&mut bus, &goals, 1.0);
    let s = bus.stats();
    assert!(s.servos[1].silent, "{s:?}");
    assert!(
        s.servos
            .iter()
            .enumerate()
            .all(|(i, v)| i == 1 || !v.silent)
    );
    let last = cycles.last().unwrap();
    assert!(!last[1].ok);
    for k in [0, 2, 3] {
        assert!(
            last[k].ok && (last[k].position_rad - 0.3).abs() < TOL,
            "joint {k}"
        );
    }
    assert!(emu.positions()[1].abs() < 1e-9);
    emu.set_fault(2, Faults::none());
    let cycles = run(&mut bus, &goals, 0.8);
    assert!(!bus.stats().servos[1].silent);
    assert!(cycles.last().unwrap()[1].ok);
}

#[test]
fn corrupted_lines_and_garbage_are_counted_and_survived() {
    let (emu, mut bus) = setup(default_joints(4));
    bus.start().unwrap();
    emu.set_fault(1, Faults::corrupt_every(3));
    emu.set_fault(3, Faults::garbage_every(2, 40));
    let goals = [-0.6, 0.2, 0.9, -0.1];
    let cycles = run(&mut bus, &goals, 1.0);
    let s = bus.stats();
    let e = emu.counters();
    assert!(e.corrupted > 5 && e.garbage_bursts > 5, "{e:?}");
    assert!(s.malformed >= e.corrupted / 2, "{s:?}");
    assert!(s.retries > 5, "{s:?}");
    assert!(!s.any_silent());
    let ok = cycles.iter().flatten().filter(|r| r.ok).count();
    assert!(
        ok * 100 >= cycles.len() * 4 * 95,
        "{ok} of {}",
        cycles.len() * 4
    );
    for (r, g) in cycles.last().unwrap().iter().zip(goals) {
        assert!((r.position_rad - g).abs() < TOL);
    }
}

#[test]
fn same_frames_over_a_can_transport() {
    let (host, motors) = mem_can_pair();
    let emu = EmulatedAkMotors::spawn_on_can(motors, "mem", AkEmuConfig::default()).unwrap();
    let cfg = AkBusConfig {
        policy: policy(),
        ..AkBusConfig::default()
    };
    let mut bus = AkBus::new(host, cfg).unwrap();
    bus.start().unwrap();
    let goals = [0.1, 0.2, 0.3, 0.4];
    let cycles = run(&mut bus, &goals, 0.8);
    for (r, g) in cycles.last().unwrap().iter().zip(goals) {
        assert!(r.ok && (r.position_rad - g).abs() < TOL);
    }
    assert_eq!(emu.device_path(), "mem");
}

#[test]
fn late_replies_are_not_taken_for_fresh_ones() {
    // At 20 kbit/s a request and its reply take 13 ms on the wire: longer
    // than the 4 ms reply timeout.
    let emu = EmulatedAkMotors::spawn(AkEmuConfig {
        ids: vec![1],
        can_bitrate: Some(20_000),
        ..AkEmuConfig::default()
    })
    .unwrap();
    let t = SlcanTransport::open(&SerialConfig::new(emu.device_path()), Bitrate::K20).unwrap();
    let mut policy = policy();
    policy.reply_timeout = Duration::from_millis(4);
    policy.retries = 0;
    policy.probe_every = 1;
    let cfg = AkBusConfig {
        joints: default_joints(1),
        policy,
        ..AkBusConfig::default()
    };
    let mut bus = AkBus::new(t, cfg).unwrap();
    assert!(bus.start().is_err());
    for _ in 0..4 {
        std::thread::sleep(Duration::from_millis(40));
        bus.write_goals(&[0.0]).unwrap();
        let r = bus.read_states().unwrap();
        assert!(!r[0].ok, "a late reply was accepted as this cycle's");
    }
    assert!(emu.counters().replies >= 4);
}

#[test]
fn port_can_be_reopened_after_the_client_goes() {
    let emu = EmulatedAkMotors::spawn(AkEmuConfig::default()).unwrap();
    let mut serial = SerialConfig::new(emu.device_path());
    serial.exclusive = false;
    for _ in 0..2 {
        let t = SlcanTransport::open(&serial, Bitrate::M1).unwrap();
        let cfg = AkBusConfig {
            policy: policy(),
            ..AkBusConfig::default()
        };
        let mut bus = AkBus::new(t, cfg).unwrap();
        bus.start().unwrap();
        assert!(bus.read_states().unwrap().iter().all(|r| r.ok));
    }
}
