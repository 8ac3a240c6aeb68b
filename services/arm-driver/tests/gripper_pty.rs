//! The driver binary and the gripper servo: an emulated XM430 on the
//! Dynamixel bus (the paper airframe's `[arm.gripper]`, id 5), driven
//! from `plan/gripper` in current-based position control; and an AK bus,
//! which has no gripper servo.

mod common;

use std::time::{Duration, Instant};

use common::{DriverProcess, Emu, Stack, sets};
use uam_msgs::{GripperCmd, JointState};
use uam_runtime::mono_ns;
use uam_servo_bus::dynamixel::table;
use uam_servo_emu::{AkEmuConfig, DynamixelEmuConfig, EmulatedAkMotors, EmulatedDynamixelBus};
use uam_test_support::unique_prefix;

const TICK: f64 = std::f64::consts::TAU / 4096.0;
/// The paper airframe's gripper: closed at 1.2 rad, 300 mA.
const CLOSED_RAD: f64 = 1.2;
const LIMIT_MA: f64 = 300.0;

fn command(stack: &mut Stack, close: bool, stamp_ns: u64) {
    let mut g = GripperCmd {
        close: u64::from(close),
        ..Default::default()
    };
    g.header.stamp_ns = stamp_ns;
    stack.gripper.publish(g).unwrap();
}

/// Collects joint states until `done` holds for the last one, at most `timeout`.
fn until(stack: &mut Stack, timeout: Duration, done: impl Fn(&JointState) -> bool) -> JointState {
    let start = Instant::now();
    while start.elapsed() < timeout {
        stack.drain();
        if let Some(s) = stack.states.last()
            && done(s)
        {
            return *s;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("not within {timeout:?}: last {:?}", stack.states.last());
}

#[test]
fn the_gripper_closes_only_on_a_fresh_command_in_mode_5_and_its_hold_is_reported() {
    let emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig {
        ids: vec![1, 2, 3, 4, 5],
        initial_positions_rad: vec![0.0, 0.1, 0.2, 0.4, 0.3],
        ..DynamixelEmuConfig::default()
    })
    .unwrap();
    let prefix = unique_prefix("dxl-gripper");
    let mut stack = Stack::new(&prefix);
    let _driver = DriverProcess::spawn(&prefix, &sets("dynamixel", &emu.device()));
    stack.wait_first_state(Duration::from_secs(30));
    // At start: mode 5, Goal Current = 300 mA / 2.69 mA = 112 units, torque
    // on, the goal where the jaws stand (0.3 rad), not open (0 rad).
    assert_eq!(
        emu.read_register(5, table::OPERATING_MODE, 1).unwrap(),
        [table::MODE_CURRENT_BASED_POSITION]
    );
    assert_eq!(
        emu.read_register(5, table::GOAL_CURRENT, 2).unwrap(),
        112i16.to_le_bytes()
    );
    assert!(emu.torque_enabled()[4]);
    let s = until(&mut stack, Duration::from_secs(5), |s| s.gripper_ok == 1);
    assert_eq!(s.gripper_configured, 1);
    assert!((s.gripper_position_rad - 0.3).abs() <= 2.0 * TICK, "{s:?}");
    assert_eq!((s.gripper_closed, s.gripper_holding), (0, 0));

    // An object between the jaws at 0.7 rad.
    emu.set_jaw_block(5, Some(0.7));
    // A stale close (0.5 s old) and one stamped 10 s ahead move nothing.
    command(&mut stack, true, mono_ns() - 500_000_000);
    stack.idle(0.3);
    command(&mut stack, true, mono_ns() + 10_000_000_000);
    stack.idle(0.3);
    assert!((emu.goals()[4] - 0.3).abs() <= TICK, "{:?}", emu.goals());
    assert!((emu.positions()[4] - 0.3).abs() <= 2.0 * TICK);
    assert!(
        stack
            .states
            .iter()
            .all(|s| s.gripper_closed == 0 && s.gripper_holding == 0)
    );

    // A fresh close: the closed goal goes to id 5; the jaws stop at the
    // object with the current at the limit, and the hold is reported.
    let n0 = stack.states.len();
    command(&mut stack, true, mono_ns());
    let held = until(&mut stack, Duration::from_secs(5), |s| {
        s.gripper_holding == 1
    });
    assert!(
        (emu.goals()[4] - CLOSED_RAD).abs() <= TICK,
        "{:?}",
        emu.goals()
    );
    assert_eq!(held.gripper_closed, 1);
    assert!(
        (held.gripper_position_rad - 0.7).abs() <= 2.0 * TICK,
        "{held:?}"
    );
    assert!(
        (held.gripper_current_ma - 112.0 * 2.69).abs() < 1.0,
        "{held:?}"
    );
    // No hold was claimed before the jaws stood at the object at the limit.
    for s in &stack.states[n0..] {
        if s.gripper_holding == 1 {
            assert!(
                s.gripper_ok == 1 && s.gripper_current_ma >= 0.8 * LIMIT_MA,
                "{s:?}"
            );
            assert!(CLOSED_RAD - s.gripper_position_rad >= 0.05, "{s:?}");
        }
    }
    // The object is taken away: the jaws close fully, no hold any more.
    emu.set_jaw_block(5, None);
    let s = until(&mut stack, Duration::from_secs(5), |s| {
        (s.gripper_position_rad - CLOSED_RAD).abs() <= 2.0 * TICK
    });
    let s = until(&mut stack, Duration::from_secs(1), |x| {
        x.header.stamp_ns > s.header.stamp_ns
    });
    assert_eq!((s.gripper_closed, s.gripper_holding), (1, 0), "{s:?}");
}

#[test]
fn an_ak_bus_reports_no_gripper_servo_and_never_a_hold() {
    let emu = EmulatedAkMotors::spawn(AkEmuConfig::default()).unwrap();
    let prefix = unique_prefix("ak-gripper");
    let mut stack = Stack::new(&prefix);
    let _driver = DriverProcess::spawn(&prefix, &sets("ak-slcan", &emu.device()));
    stack.wait_first_state(Duration::from_secs(30));
    command(&mut stack, true, mono_ns());
    let s = until(&mut stack, Duration::from_secs(5), |s| {
        s.gripper_closed == 1
    });
    stack.idle(0.3);
    assert_eq!(s.gripper_configured, 0);
    assert!(
        stack
            .states
            .iter()
            .all(|s| s.gripper_configured == 0 && s.gripper_ok == 0 && s.gripper_holding == 0)
    );
}
