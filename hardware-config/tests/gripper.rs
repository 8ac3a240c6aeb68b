//! `[arm.gripper]`: the shipped airframe's gripper servo, and the keys its
//! validation names.

use uam_config::bus::gripper_config;
use uam_config::{Airframe, ConfigError};

fn refused(sets: &[&str]) -> String {
    let s: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match Airframe::paper_with(&s) {
        Err(e @ ConfigError::Invalid { .. }) => e.to_string(),
        other => panic!("{sets:?} accepted: {other:?}"),
    }
}

#[test]
fn the_shipped_airframe_has_an_xm430_gripper_on_the_dynamixel_bus() {
    let a = Airframe::paper();
    let g = gripper_config(&a).expect("a gripper servo");
    assert_eq!(g.servo_id, 5);
    assert_eq!((g.open_rad, g.closed_rad), (0.0, 1.2));
    assert_eq!(g.current_limit_ma, 300.0);
    assert_eq!(g.current_unit_ma, 2.69);
    assert_eq!(g.goal_current_raw(), 112);
    // An AK bus has no Dynamixel gripper, whatever the table says.
    let ak = Airframe::paper_with(&["arm.bus.kind=ak-slcan".to_string()]).unwrap();
    assert!(ak.arm.gripper.is_some() && gripper_config(&ak).is_none());
}

#[test]
fn bad_gripper_values_are_refused_by_key() {
    for (set, key) in [
        ("arm.gripper.servo_id=3", "arm.gripper.servo_id"),
        ("arm.gripper.servo_id=0", "arm.gripper.servo_id"),
        ("arm.gripper.servo_id=253", "arm.gripper.servo_id"),
        ("arm.gripper.closed_rad=0.0", "arm.gripper.closed_rad"),
        ("arm.gripper.open_rad=4.0", "arm.gripper.open_rad"),
        (
            "arm.gripper.current_limit_ma=0.0",
            "arm.gripper.current_limit_ma",
        ),
        (
            "arm.gripper.current_limit_ma=5000.0",
            "arm.gripper.current_limit_ma",
        ),
        (
            "arm.gripper.hold_margin_rad=2.0",
            "arm.gripper.hold_margin_rad",
        ),
        (
            "arm.gripper.hold_current_fraction=1.5",
            "arm.gripper.hold_current_fraction",
        ),
    ] {
        let e = refused(&[set]);
        assert!(e.contains(key), "{set}: {e}");
    }
}
