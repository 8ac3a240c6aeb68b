//! PX4 without GPS: the position estimate comes from external vision only.

use std::f64::consts::FRAC_PI_2;

use uam_kinematics::frames::rpy_to_quat;
use uam_mavlink_link::mavlink::dialects::common::{
    MavEstimatorType, MavMessage, MavResult, ODOMETRY_DATA,
};
use uam_mavlink_link::messages::{arm_disarm, message_id, set_mode, velocity_setpoint};
use uam_mavlink_link::telemetry::{Telemetry, parse_telemetry};
use uam_mavlink_link::{MavHeader, Px4Mode, Target, VelocitySetpoint, VisionPose, vision_odometry};
use uam_px4_emu::{EmulatorConfig, PilotAction, PlantState, Px4Emulator};

const MS: u64 = 1_000_000;
const GCS: MavHeader = MavHeader {
    system_id: 1,
    component_id: 191,
    sequence: 0,
};

fn ev(t_ms: u64) -> MavMessage {
    vision_odometry(&VisionPose {
        time_usec: t_ms * 1_000,
        position_enu_m: [1.0, 2.0, 3.0],
        quat_wxyz: rpy_to_quat([0.0, 0.0, FRAC_PI_2]),
        reset_counter: 0,
        quality: 100,
    })
}

fn sp() -> MavMessage {
    velocity_setpoint(
        0,
        Target::default(),
        &VelocitySetpoint {
            velocity_enu_mps: [0.5, 0.0, 0.0],
            yaw_rate_radps: 0.0,
        },
    )
}

/// Setpoints (and EV when `with_ev`) every 20 ms in `[from, to]` ms, ticking too.
fn run(ap: &mut Px4Emulator, from: u64, to: u64, with_ev: bool) -> Vec<MavMessage> {
    let mut out = Vec::new();
    let mut t = from;
    while t <= to {
        ap.handle(t * MS, &GCS, &sp());
        if with_ev {
            ap.handle(t * MS, &GCS, &ev(t));
        }
        out.extend(ap.tick(t * MS, &plant()));
        t += 20;
    }
    out
}

fn plant() -> PlantState {
    PlantState {
        position_enu_m: [9.0, 9.0, 9.0], // truth differs from the EV pose
        ..PlantState::default()
    }
}

fn result(replies: &[MavMessage]) -> MavResult {
    match replies {
        [MavMessage::COMMAND_ACK(a)] => a.result,
        other => panic!("expected one ack, got {other:?}"),
    }
}

fn local_positions(msgs: &[MavMessage]) -> Vec<[f64; 3]> {
    msgs.iter()
        .filter_map(|m| match parse_telemetry(m) {
            Some(Telemetry::LocalPosition(p)) => Some(p.position_enu_m),
            _ => None,
        })
        .collect()
}

#[test]
fn without_external_vision_position_modes_and_arming_in_them_are_refused() {
    let mut ap = Px4Emulator::new(EmulatorConfig::default());
    assert!(
        ap.config().external_vision.required,
        "PX4 without GPS by default"
    );
    let out = run(&mut ap, 0, 1_500, false);
    assert!(!ap.position_valid(1_500 * MS));
    assert!(
        local_positions(&out).is_empty(),
        "no LOCAL_POSITION_NED without a position"
    );
    let t = 1_500 * MS;
    let tr = MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
    // Setpoints stream at 50 Hz, yet OFFBOARD is refused: no position.
    let off = set_mode(Target::default(), Px4Mode::Offboard);
    assert_eq!(result(&ap.handle(t, &GCS, &off)), tr);
    assert_eq!(ap.pilot(t, PilotAction::SetMode(Px4Mode::Position)), tr);
    // Arming in Hold (the initial mode) needs a position too.
    assert_eq!(
        result(&ap.handle(t, &GCS, &arm_disarm(Target::default(), true))),
        tr
    );
    assert_eq!(ap.pilot(t, PilotAction::Arm), tr);
    assert!(!ap.armed());
    // Altitude needs none: the pilot can fly there.
    assert_eq!(
        ap.pilot(t, PilotAction::SetMode(Px4Mode::Altitude)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        ap.pilot(t, PilotAction::Arm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let s = ap.stats();
    assert_eq!((s.position_refusals, s.offboard_refusals), (4, 1));
}

#[test]
fn with_external_vision_offboard_engages_and_the_position_is_the_vision_pose() {
    let mut ap = Px4Emulator::new(EmulatorConfig::default());
    let out = run(&mut ap, 0, 1_500, true);
    assert!(ap.position_valid(1_500 * MS));
    let lp = local_positions(&out);
    assert!(lp.len() > 50, "{} LOCAL_POSITION_NED", lp.len());
    for p in lp {
        for (a, b) in p.iter().zip([1.0, 2.0, 3.0]) {
            assert!((a - b).abs() < 1e-5, "{p:?} is not the EV pose");
        }
    }
    let (_, pose) = ap.external_vision().expect("EV kept");
    assert_eq!(pose.reset_counter, 0);
    let t = 1_500 * MS;
    assert_eq!(
        ap.pilot(t, PilotAction::Arm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        ap.pilot(t, PilotAction::SetMode(Px4Mode::Offboard)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(ap.command().setpoint.velocity_enu_mps, [0.5, 0.0, 0.0]);
    assert!(ap.stats().ev_samples >= 75);
}

/// PX4 with an RC (or joystick): Altitude and Position mode can run as fallbacks.
fn with_rc() -> EmulatorConfig {
    EmulatorConfig {
        manual_control: true,
        ..EmulatorConfig::default()
    }
}

#[test]
fn offboard_falls_back_to_altitude_when_vision_goes_stale() {
    let mut ap = Px4Emulator::new(with_rc());
    run(&mut ap, 0, 1_500, true);
    let t = 1_500 * MS;
    assert_eq!(
        ap.pilot(t, PilotAction::Arm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        ap.pilot(t, PilotAction::SetMode(Px4Mode::Offboard)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    // Setpoints go on, EV stops after 1500 ms. PX4 dead-reckons: 5 s later
    // the position is still valid (EKF2_NOAID_TOUT).
    run(&mut ap, 1_520, 6_500, false);
    assert_eq!(ap.mode(), Px4Mode::Offboard);
    let out = run(&mut ap, 6_520, 6_700, false);
    assert_eq!(ap.mode(), Px4Mode::Altitude);
    assert!(ap.armed());
    assert_eq!(ap.command().setpoint, VelocitySetpoint::ZERO, "holds");
    assert_eq!(ap.stats().position_losses, 1);
    // No position streamed once it is lost.
    assert!(local_positions(&out).is_empty());
    // EV back: the pilot may select OFFBOARD again; Altitude is not left on its own.
    run(&mut ap, 6_720, 7_000, true);
    assert_eq!(ap.mode(), Px4Mode::Altitude);
    assert_eq!(
        ap.pilot(7_000 * MS, PilotAction::SetMode(Px4Mode::Offboard)),
        MavResult::MAV_RESULT_ACCEPTED
    );
}

#[test]
fn without_rc_offboard_without_vision_descends() {
    // No manual control signal (PX4's SITL default): Position, Altitude and
    // Stabilized cannot run, Hold, Return and Land need a position, so PX4
    // ends in Descend, reported as AUTO.LAND.
    let mut ap = Px4Emulator::new(EmulatorConfig::default());
    run(&mut ap, 0, 1_500, true);
    assert_eq!(
        ap.pilot(1_500 * MS, PilotAction::Arm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        ap.pilot(1_500 * MS, PilotAction::SetMode(Px4Mode::Offboard)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    // The vehicle climbed 2 m above home before the vision went away.
    let mut higher = ev(1_510);
    if let MavMessage::ODOMETRY(d) = &mut higher {
        d.z -= 2.0;
    }
    ap.handle(1_510 * MS, &GCS, &higher);
    run(&mut ap, 1_520, 6_700, false);
    assert_eq!(ap.mode(), Px4Mode::AutoLand);
    assert!(ap.armed());
    let v = ap.command().setpoint.velocity_enu_mps;
    assert_eq!(v, [0.0, 0.0, -0.7], "MPC_LAND_SPEED down");
    assert_eq!(ap.stats().position_losses, 1);
}

#[test]
fn hold_without_vision_lands_and_position_mode_goes_to_altitude() {
    let mut ap = Px4Emulator::new(EmulatorConfig::default());
    run(&mut ap, 0, 500, true);
    assert_eq!(
        ap.pilot(500 * MS, PilotAction::Arm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    run(&mut ap, 520, 5_700, false);
    // Hold (AUTO.LOITER) cannot run without a position: PX4 ends in Descend,
    // reported as AUTO.LAND.
    assert_eq!(ap.mode(), Px4Mode::AutoLand);
    assert_eq!(ap.stats().position_losses, 1, "counted once");
    // It never left home's height: landed, and disarmed COM_DISARM_LAND later.
    assert_eq!(ap.command().setpoint, VelocitySetpoint::ZERO);
    run(&mut ap, 5_720, 7_700, false);
    assert!(!ap.armed());
    assert_eq!(ap.stats().landings, 1);
    let mut ap = Px4Emulator::new(with_rc());
    run(&mut ap, 0, 500, true);
    assert_eq!(
        ap.pilot(500 * MS, PilotAction::SetMode(Px4Mode::Position)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        ap.pilot(500 * MS, PilotAction::Arm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    run(&mut ap, 520, 5_700, false);
    assert_eq!(ap.mode(), Px4Mode::Altitude);
    assert_eq!(ap.stats().position_losses, 1);
}

#[test]
fn odometry_ekf2_would_not_fuse_gives_no_position() {
    let mut ap = Px4Emulator::new(EmulatorConfig::default());
    let MavMessage::ODOMETRY(good) = ev(0) else {
        unreachable!()
    };
    // MOCAP goes to PX4's vehicle_mocap_odometry, which EKF2 does not read.
    let mocap = MavMessage::ODOMETRY(ODOMETRY_DATA {
        estimator_type: MavEstimatorType::MAV_ESTIMATOR_TYPE_MOCAP,
        ..good
    });
    for t in 0..50 {
        ap.handle(t * 20 * MS, &GCS, &mocap);
    }
    assert!(!ap.position_valid(1_000 * MS));
    assert_eq!((ap.stats().ev_samples, ap.stats().ev_ignored), (0, 50));
}

#[test]
fn a_vehicle_that_needs_no_vision_streams_the_truth() {
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    assert!(
        ap.stream_period_ns(message_id::LOCAL_POSITION_NED)
            .is_some()
    );
    let out = run(&mut ap, 0, 200, false);
    assert!(ap.position_valid(200 * MS));
    let lp = local_positions(&out);
    assert!(!lp.is_empty());
    assert!(lp.iter().all(|p| *p == [9.0, 9.0, 9.0]));
}

#[test]
fn acceleration_setpoints_need_no_position_estimate() {
    use uam_mavlink_link::mavlink::dialects::common::{
        MavFrame, PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA,
    };
    let mut ap = Px4Emulator::new(EmulatorConfig::default());
    let off = set_mode(Target::default(), Px4Mode::Offboard);
    // A velocity setpoint without EV: refused (PX4 needs a local velocity).
    ap.handle(0, &GCS, &sp());
    assert_eq!(
        result(&ap.handle(MS, &GCS, &off)),
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
    );
    // Acceleration only (all but afx, afy, afz and yaw rate ignored): the
    // attitude is enough.
    let acc = MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        afx: 0.5,
        type_mask: PositionTargetTypemask::from_bits_retain(0x043F),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    });
    ap.handle(2 * MS, &GCS, &acc);
    assert_eq!(
        result(&ap.handle(3 * MS, &GCS, &off)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        result(&ap.handle(3 * MS, &GCS, &arm_disarm(Target::default(), true))),
        MavResult::MAV_RESULT_ACCEPTED
    );
    // The acceleration is integrated into the velocity command: 0.5 m/s² north for 1 s.
    let mut t = 3;
    while t <= 1_003 {
        ap.handle(t * MS, &GCS, &acc);
        ap.tick(t * MS, &PlantState::default());
        t += 10;
    }
    let v = ap.command().setpoint.velocity_enu_mps;
    assert!((v[1] - 0.5).abs() < 0.01 && v[0].abs() < 1e-9, "{v:?}");
}
