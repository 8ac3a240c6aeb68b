//! Telemetry: the emulated autopilot's NED/FRD encoding and the parser's ENU/FLU decoding.

use std::f64::consts::FRAC_PI_2;

use uam_mavlink_link::MavMessage;
use uam_mavlink_link::telemetry::{Telemetry, parse_telemetry};
use uam_px4_emu::PlantState;
use uam_px4_emu::emulator::{attitude, attitude_quaternion, local_position_ned, odometry};

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

fn plant() -> PlantState {
    PlantState {
        position_enu_m: [1.0, -2.0, 3.0],
        velocity_enu_mps: [0.5, 0.25, -0.75],
        rpy_rad: [0.1, -0.2, 0.7],
        body_rates_flu_radps: [0.01, -0.02, 0.3],
    }
}

#[test]
fn local_position_known_vector_and_round_trip() {
    let msg = local_position_ned(5, &plant());
    let MavMessage::LOCAL_POSITION_NED(d) = &msg else {
        panic!()
    };
    // ENU (1, -2, 3) is 2 m south, 1 m east, 3 m up: NED (-2, 1, -3).
    assert_eq!((d.x, d.y, d.z), (-2.0, 1.0, -3.0));
    assert_eq!((d.vx, d.vy, d.vz), (0.25, 0.5, 0.75));
    let Some(Telemetry::LocalPosition(p)) = parse_telemetry(&msg) else {
        panic!()
    };
    assert_eq!(p.time_boot_ms, 5);
    assert!(close(&p.position_enu_m, &plant().position_enu_m, 1e-6));
    assert!(close(&p.velocity_enu_mps, &plant().velocity_enu_mps, 1e-6));
}

#[test]
fn attitude_known_vectors() {
    // Facing north in ENU is yaw π/2; in NED it is 0. Nose up (ENU pitch −θ about
    // the left axis) is positive NED pitch.
    let p = PlantState {
        rpy_rad: [0.2, -0.3, FRAC_PI_2],
        body_rates_flu_radps: [0.1, 0.2, 0.3],
        ..PlantState::default()
    };
    let MavMessage::ATTITUDE(d) = attitude(0, &p) else {
        panic!()
    };
    assert!((f64::from(d.roll) - 0.2).abs() < 1e-6);
    assert!((f64::from(d.pitch) - 0.3).abs() < 1e-6);
    assert!(f64::from(d.yaw).abs() < 1e-6);
    // FLU rates (p, q, r) are FRD (p, −q, −r).
    assert!(close(
        &[d.rollspeed, d.pitchspeed, d.yawspeed].map(f64::from),
        &[0.1, -0.2, -0.3],
        1e-6
    ));
    // Facing east (ENU yaw 0) is NED yaw π/2.
    let east = PlantState::default();
    let MavMessage::ATTITUDE(d) = attitude(0, &east) else {
        panic!()
    };
    assert!((f64::from(d.yaw) - FRAC_PI_2).abs() < 1e-6);
}

#[test]
fn attitude_round_trips_through_euler_and_quaternion() {
    for msg in [attitude(9, &plant()), attitude_quaternion(9, &plant())] {
        let Some(Telemetry::Attitude(a)) = parse_telemetry(&msg) else {
            panic!()
        };
        assert_eq!(a.time_boot_ms, 9);
        assert!(close(&a.rpy_rad, &plant().rpy_rad, 1e-5), "{:?}", a.rpy_rad);
        assert!(close(
            &a.body_rates_flu_radps,
            &plant().body_rates_flu_radps,
            1e-6
        ));
        let n: f64 = a.quat_wxyz.iter().map(|x| x * x).sum();
        assert!((n - 1.0).abs() < 1e-9);
    }
}

#[test]
fn odometry_round_trip_with_body_frame_velocity() {
    let msg = odometry(1234, &plant());
    let MavMessage::ODOMETRY(d) = &msg else {
        panic!()
    };
    assert!(d.pose_covariance[0].is_nan());
    let Some(Telemetry::Odometry(o)) = parse_telemetry(&msg) else {
        panic!()
    };
    assert_eq!(o.time_usec, 1234);
    assert!(close(&o.position_enu_m, &plant().position_enu_m, 1e-6));
    assert!(
        close(&o.velocity_enu_mps, &plant().velocity_enu_mps, 1e-5),
        "{:?}",
        o.velocity_enu_mps
    );
    assert!(close(
        &o.body_rates_flu_radps,
        &plant().body_rates_flu_radps,
        1e-6
    ));
}

#[test]
fn non_finite_or_degenerate_telemetry_is_dropped() {
    let MavMessage::LOCAL_POSITION_NED(mut d) = local_position_ned(0, &plant()) else {
        panic!()
    };
    d.z = f32::INFINITY;
    assert_eq!(parse_telemetry(&MavMessage::LOCAL_POSITION_NED(d)), None);
    let MavMessage::ATTITUDE_QUATERNION(mut q) = attitude_quaternion(0, &plant()) else {
        panic!()
    };
    (q.q1, q.q2, q.q3, q.q4) = (0.0, 0.0, 0.0, 0.0);
    assert_eq!(parse_telemetry(&MavMessage::ATTITUDE_QUATERNION(q)), None);
    let MavMessage::ATTITUDE(mut a) = attitude(0, &plant()) else {
        panic!()
    };
    a.yaw = f32::NAN;
    assert_eq!(parse_telemetry(&MavMessage::ATTITUDE(a)), None);
}
