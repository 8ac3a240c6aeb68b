//! Tests of the estimator's pure core.

use std::f64::consts::PI;

use uam_config::Airframe;
use uam_kinematics::{BodyPose, UamModel, ee_pose_world, frames::wrap_angle};
use uam_msgs::{AutopilotState, InvalidReasons, JointState, MocapPose, UamState};

use uam_test_support::TestRng;

use crate::{Estimator, EstimatorParams};

const DT_NS: u64 = 1_000_000_000 / 120;

fn pose(t_ns: u64, p: [f64; 3], yaw: f64) -> MocapPose {
    let mut m = MocapPose {
        position_w_m: p,
        rpy_rad: [0.0, 0.0, yaw],
        tracked: 1,
        ..Default::default()
    };
    m.header.stamp_ns = t_ns;
    m
}

fn joints(t_ns: u64, q: [f64; 4]) -> JointState {
    let mut j = JointState {
        count: 4,
        servo_ok_mask: 0b1111,
        ..Default::default()
    };
    j.q_rad[..4].copy_from_slice(&q);
    j.header.stamp_ns = t_ns;
    j
}

fn autopilot(t_ns: u64, roll: f64, pitch: f64) -> AutopilotState {
    let mut a = AutopilotState {
        rpy_rad: [roll, pitch, 0.3],
        attitude_valid: 1,
        ..Default::default()
    };
    a.header.stamp_ns = t_ns;
    a
}

fn estimator() -> Estimator {
    Estimator::from_airframe(&Airframe::paper())
}

/// Feeds body and target at 120 Hz from `t0` for `n` samples (joints and
/// autopilot along), returns the last state.
fn run(
    e: &mut Estimator,
    t0: u64,
    n: u64,
    body: impl Fn(f64) -> [f64; 3],
    target: impl Fn(f64) -> [f64; 3],
) -> UamState {
    let mut s = UamState::default();
    for k in 0..n {
        let t = t0 + k * DT_NS;
        let ts = t as f64 * 1e-9;
        e.on_joints(&joints(t, [0.0, 0.2, 0.1, 0.0]), t);
        e.on_autopilot(&autopilot(t, 0.0, 0.0), t);
        e.on_target(&pose(t, target(ts), 0.0), t);
        s = e.on_body(&pose(t, body(ts), 0.0), t);
    }
    s
}

#[test]
fn converges_on_noisy_constant_velocity_data() {
    // Acceleration noise matched to constant-velocity motion; the shipped
    // 2 m/s² (a manoeuvring vehicle) leaves about 3 cm/s of velocity noise
    // at 1 mm of position noise.
    let mut a = Airframe::paper();
    a.estimator.accel_noise_mps2 = 0.3;
    let mut e = Estimator::from_airframe(&a);
    let mut rng = TestRng::new(0x1234_5678_9abc_def1);
    let v = [0.3, -0.2, 0.1];
    let p0 = [1.0, 2.0, 1.5];
    let mut worst = 0.0_f64;
    for k in 0..240u64 {
        let t = k * DT_NS;
        let ts = t as f64 * 1e-9;
        let truth = [0, 1, 2].map(|i| p0[i] + v[i] * ts);
        let z = truth.map(|x| x + rng.gauss(0.001));
        e.on_joints(&joints(t, [0.0; 4]), t);
        e.on_target(&pose(t, z, 0.0), t);
        let s = e.on_body(&pose(t, z, 0.0), t);
        if k >= 120 {
            for (i, vi) in v.iter().enumerate() {
                worst = worst
                    .max((s.body_velocity_w_mps[i] - vi).abs())
                    .max((s.target_velocity_w_mps[i] - vi).abs());
            }
        }
    }
    assert!(worst < 0.02, "velocity error {worst} m/s after 1 s");
}

#[test]
fn valid_state_carries_fk_and_target_velocity() {
    let mut e = estimator();
    let s = run(
        &mut e,
        0,
        120,
        |_| [0.5, 0.0, 1.0],
        |t| [2.0 + 0.1 * t, 0.0, 0.75],
    );
    assert_eq!(s.valid, 1, "reasons {:#x}", s.invalid_reasons);
    assert!((s.target_velocity_w_mps[0] - 0.1).abs() < 0.01);
    let body = BodyPose {
        position: s.body_position_w_m,
        rpy: s.body_rpy_rad,
    };
    let x = ee_pose_world(&UamModel::paper(), &body, &s.q_rad[..4]).unwrap();
    for (e, x) in s.ee_position_w_m.iter().zip(x) {
        assert!((e - x).abs() < 1e-12);
    }
    assert_eq!(s.joint_count, 4);
}

#[test]
fn outlier_is_rejected_then_track_restarts() {
    let mut a = Airframe::paper();
    a.estimator.reset_after_outliers = 3;
    let mut e = Estimator::from_airframe(&a);
    let mut t = 0;
    for _ in 0..60 {
        e.on_joints(&joints(t, [0.0; 4]), t);
        e.on_target(&pose(t, [2.0, 0.0, 0.7], 0.0), t);
        e.on_body(&pose(t, [0.0, 0.0, 1.0], 0.0), t);
        t += DT_NS;
    }
    // One jump of 0.5 m: rejected, counted, flagged but still plannable.
    e.on_joints(&joints(t, [0.0; 4]), t);
    e.on_target(&pose(t, [2.0, 0.0, 0.7], 0.0), t);
    let s = e.on_body(&pose(t, [0.5, 0.0, 1.0], 0.0), t);
    assert!(s.reasons().contains(InvalidReasons::BODY_OUTLIER));
    assert_eq!(s.valid, 1);
    assert!(s.body_position_w_m[0].abs() < 0.01);
    assert_eq!(s.outliers_rejected, 1);
    assert_eq!(e.counters.outliers, 1);
    // Back on track: the flag clears.
    t += DT_NS;
    e.on_target(&pose(t, [2.0, 0.0, 0.7], 0.0), t);
    let s = e.on_body(&pose(t, [0.0, 0.0, 1.0], 0.0), t);
    assert!(!s.reasons().contains(InvalidReasons::BODY_OUTLIER));
    // The body really moved: after three outliers in a row the track restarts there.
    let mut last = s;
    for _ in 0..3 {
        t += DT_NS;
        e.on_joints(&joints(t, [0.0; 4]), t);
        e.on_target(&pose(t, [2.0, 0.0, 0.7], 0.0), t);
        last = e.on_body(&pose(t, [0.5, 0.0, 1.0], 0.0), t);
    }
    assert!((last.body_position_w_m[0] - 0.5).abs() < 1e-9);
    assert!(!last.reasons().contains(InvalidReasons::BODY_OUTLIER));
    assert_eq!(e.counters.outliers, 3);
    assert_eq!(e.counters.resets, 1);
}

#[test]
fn stale_inputs_make_the_state_invalid() {
    let mut e = estimator();
    // Nothing but a body sample: target and joints absent.
    let s = e.on_body(&pose(0, [0.0, 0.0, 1.0], 0.0), 0);
    assert_eq!(s.valid, 0);
    assert!(s.reasons().contains(InvalidReasons::TARGET_STALE));
    assert!(s.reasons().contains(InvalidReasons::JOINTS_STALE));
    assert!(!s.reasons().contains(InvalidReasons::BODY_STALE));

    let mut e = estimator();
    let s = run(&mut e, 0, 60, |_| [0.0, 0.0, 1.0], |_| [2.0, 0.0, 0.7]);
    assert_eq!(s.valid, 1);
    let t_last = 59 * DT_NS;
    // Joints and target stop; the body goes on. Within the timeout: still valid.
    let t = t_last + 50_000_000;
    let s = e.on_body(&pose(t, [0.0, 0.0, 1.0], 0.0), t);
    assert_eq!(s.valid, 1, "reasons {:#x}", s.invalid_reasons);
    // Past it (100 ms): invalid, with the reasons.
    let t = t_last + 250_000_000;
    let s = e.on_body(&pose(t, [0.0, 0.0, 1.0], 0.0), t);
    assert_eq!(s.valid, 0);
    assert!(s.reasons().contains(InvalidReasons::TARGET_STALE));
    assert!(s.reasons().contains(InvalidReasons::JOINTS_STALE));
    assert!(s.reasons().contains(InvalidReasons::AUTOPILOT_STALE));
    // A body sample received long after it was taken is stale too.
    let late = t + DT_NS;
    let s = e.state_at(late, late + 200_000_000);
    assert!(s.reasons().contains(InvalidReasons::BODY_STALE));
}

#[test]
fn attitude_from_autopilot_when_fresh_else_mocap() {
    let mut e = estimator();
    let mut t = 0;
    for _ in 0..10 {
        e.on_joints(&joints(t, [0.0; 4]), t);
        e.on_target(&pose(t, [2.0, 0.0, 0.7], 0.0), t);
        e.on_autopilot(&autopilot(t, 0.05, -0.04), t);
        let mut m = pose(t, [0.0, 0.0, 1.0], 0.2);
        m.rpy_rad[0] = 0.01;
        m.rpy_rad[1] = 0.02;
        let s = e.on_body(&m, t);
        assert_eq!(s.body_rpy_rad[0], 0.05);
        assert_eq!(s.body_rpy_rad[1], -0.04);
        t += DT_NS;
    }
    // Autopilot silent for 300 ms (> 200 ms): mocap roll and pitch, not fatal.
    let mut s = UamState::default();
    for _ in 0..36 {
        e.on_joints(&joints(t, [0.0; 4]), t);
        e.on_target(&pose(t, [2.0, 0.0, 0.7], 0.0), t);
        let mut m = pose(t, [0.0, 0.0, 1.0], 0.2);
        m.rpy_rad[0] = 0.01;
        m.rpy_rad[1] = 0.02;
        s = e.on_body(&m, t);
        t += DT_NS;
    }
    assert_eq!(s.body_rpy_rad[0], 0.01);
    assert_eq!(s.body_rpy_rad[1], 0.02);
    assert!(s.reasons().contains(InvalidReasons::AUTOPILOT_STALE));
    assert_eq!(s.valid, 1);
}

#[test]
fn yaw_is_tracked_across_plus_minus_pi() {
    let mut e = estimator();
    let rate = 0.5;
    let mut s = UamState::default();
    // From 2.5 rad through π to about −2.6 rad in 2 s.
    for k in 0..240u64 {
        let t = k * DT_NS;
        let yaw = wrap_angle(2.5 + rate * t as f64 * 1e-9);
        e.on_joints(&joints(t, [0.0; 4]), t);
        e.on_target(&pose(t, [2.0, 0.0, 0.7], yaw), t);
        s = e.on_body(&pose(t, [0.0, 0.0, 1.0], yaw), t);
        if k > 60 {
            assert!(wrap_angle(s.body_rpy_rad[2] - yaw).abs() < 0.01, "k {k}");
            assert!((s.body_yaw_rate_radps - rate).abs() < 0.05, "k {k}");
            assert!(s.body_rpy_rad[2] > -PI && s.body_rpy_rad[2] <= PI);
        }
    }
    assert!(s.body_rpy_rad[2] < -2.0);
    assert!((s.target_yaw_rate_radps - rate).abs() < 0.05);
    assert!(!s.reasons().contains(InvalidReasons::BODY_OUTLIER));
}

#[test]
fn dropouts_shorter_than_the_timeout_are_bridged() {
    let mut e = estimator();
    let v = 0.2;
    run(&mut e, 0, 120, |t| [v * t, 0.0, 1.0], |_| [2.0, 0.0, 0.7]);
    // 60 ms without body or target tracking.
    let mut t = 120 * DT_NS;
    let mut s = UamState::default();
    for _ in 0..7 {
        e.on_joints(&joints(t, [0.0; 4]), t);
        let mut m = pose(t, [0.0; 3], 0.0);
        m.tracked = 0;
        e.on_target(&m, t);
        s = e.on_body(&m, t);
        assert_eq!(s.valid, 1);
        t += DT_NS;
    }
    let truth = v * (t - DT_NS) as f64 * 1e-9;
    assert!((s.body_position_w_m[0] - truth).abs() < 0.005);
    assert!((s.target_position_w_m[0] - 2.0).abs() < 0.005);
    assert_eq!(e.counters.untracked, 14);
    // Longer than the timeout: stale.
    for _ in 0..10 {
        let mut m = pose(t, [0.0; 3], 0.0);
        m.tracked = 0;
        e.on_joints(&joints(t, [0.0; 4]), t);
        s = e.on_body(&m, t);
        t += DT_NS;
    }
    assert_eq!(s.valid, 0);
    assert!(s.reasons().contains(InvalidReasons::BODY_STALE));
}

#[test]
fn non_finite_inputs_are_dropped_and_flagged() {
    let mut e = estimator();
    run(&mut e, 0, 30, |_| [0.0, 0.0, 1.0], |_| [2.0, 0.0, 0.7]);
    let t = 30 * DT_NS;
    e.on_target(&pose(t, [2.0, 0.0, 0.7], 0.0), t);
    let s = e.on_body(&pose(t, [f64::NAN, 0.0, 1.0], 0.0), t);
    assert_eq!(s.valid, 0);
    assert!(s.reasons().contains(InvalidReasons::NON_FINITE));
    assert!(s.body_position_w_m.iter().all(|x| x.is_finite()));
    assert_eq!(e.counters.non_finite, 1);
    // A NaN joint reading.
    let mut j = joints(t, [0.0; 4]);
    j.q_rad[2] = f64::INFINITY;
    e.on_joints(&j, t);
    let t = t + DT_NS;
    e.on_target(&pose(t, [2.0, 0.0, 0.7], 0.0), t);
    let s = e.on_body(&pose(t, [0.0, 0.0, 1.0], 0.0), t);
    assert!(s.reasons().contains(InvalidReasons::NON_FINITE));
    assert!(s.q_rad.iter().all(|x| x.is_finite()));
    // Good inputs again: valid.
    e.on_joints(&joints(t, [0.0; 4]), t);
    let t = t + DT_NS;
    e.on_target(&pose(t, [2.0, 0.0, 0.7], 0.0), t);
    let s = e.on_body(&pose(t, [0.0, 0.0, 1.0], 0.0), t);
    assert_eq!(s.valid, 1, "reasons {:#x}", s.invalid_reasons);
    assert_eq!(e.counters.non_finite, 2);
}

#[test]
fn out_of_order_and_short_joint_states() {
    let mut e = estimator();
    run(&mut e, 0, 30, |_| [0.0, 0.0, 1.0], |_| [2.0, 0.0, 0.7]);
    let s = e.on_body(&pose(10 * DT_NS, [9.0, 0.0, 1.0], 0.0), 30 * DT_NS);
    assert_eq!(e.counters.out_of_order, 1);
    assert!(s.body_position_w_m[0].abs() < 0.01);
    let t = 31 * DT_NS;
    let mut j = joints(t, [0.0; 4]);
    j.count = 3;
    e.on_joints(&j, t);
    e.on_target(&pose(t, [2.0, 0.0, 0.7], 0.0), t);
    let s = e.on_body(&pose(t, [0.0, 0.0, 1.0], 0.0), t);
    assert!(s.reasons().contains(InvalidReasons::JOINT_COUNT));
    assert_eq!(s.valid, 0);
    let _ = EstimatorParams::from_airframe(&Airframe::paper());
}

#[test]
fn the_target_track_takes_its_own_acceleration_noise() {
    let mut a = Airframe::paper();
    let p = EstimatorParams::from_airframe(&a);
    assert_eq!(p.body.accel_noise_mps2, 2.0);
    assert_eq!(p.target.accel_noise_mps2, 0.1);
    assert_eq!(p.target.gate_m, p.body.gate_m);
    a.estimator.target_accel_noise_mps2 = 0.4;
    assert_eq!(
        EstimatorParams::from_airframe(&a).target.accel_noise_mps2,
        0.4
    );
}

const AHEAD_NS: u64 = 10_000_000_000;

#[test]
fn a_future_stamped_body_sample_is_dropped_and_the_track_goes_on() {
    let mut e = estimator();
    let v = 0.2;
    run(&mut e, 0, 60, |t| [v * t, 0.0, 1.0], |_| [2.0, 0.0, 0.7]);
    // One body sample stamped 10 s ahead (a wall-clock or foreign publisher).
    let t = 60 * DT_NS;
    e.on_target(&pose(t, [2.0, 0.0, 0.7], 0.0), t);
    let s = e.on_body(&pose(t + AHEAD_NS, [9.0, 0.0, 1.0], 0.0), t);
    assert_eq!(e.counters.future, 1);
    assert!(s.reasons().contains(InvalidReasons::FUTURE_STAMP));
    assert!(s.header.stamp_ns <= t, "the state took the future stamp");
    assert!(s.body_position_w_m[0] < 1.0, "the future sample was fused");
    let (state, detail) = e.health(t);
    assert_eq!(state, uam_msgs::ServiceState::Degraded);
    assert!(detail.contains("future_stamp"), "{detail}");
    // Later, correct samples are fused: the track follows the body on.
    let s = run(
        &mut e,
        61 * DT_NS,
        120,
        |t| [v * t, 0.0, 1.0],
        |_| [2.0, 0.0, 0.7],
    );
    let truth = v * (180 * DT_NS) as f64 * 1e-9;
    assert!((s.body_position_w_m[0] - truth).abs() < 0.01, "{s:?}");
    assert_eq!(s.valid, 1, "reasons {:#x}", s.invalid_reasons);
    assert!(!s.reasons().contains(InvalidReasons::FUTURE_STAMP));
    assert_eq!(e.counters.out_of_order, 0);
    assert_eq!(e.health(180 * DT_NS).0, uam_msgs::ServiceState::Ok);
}

#[test]
fn future_stamped_target_joint_and_autopilot_samples_are_dropped_and_counted() {
    let mut e = estimator();
    run(&mut e, 0, 60, |_| [0.0, 0.0, 1.0], |_| [2.0, 0.0, 0.7]);
    let t = 60 * DT_NS;
    e.on_target(&pose(t + AHEAD_NS, [5.0, 0.0, 0.7], 0.0), t);
    e.on_joints(&joints(t + AHEAD_NS, [1.0; 4]), t);
    e.on_autopilot(&autopilot(t + AHEAD_NS, 0.3, 0.3), t);
    let s = e.on_body(&pose(t, [0.0, 0.0, 1.0], 0.0), t);
    assert_eq!(e.counters.future, 3);
    assert!(s.reasons().contains(InvalidReasons::FUTURE_STAMP));
    assert!((s.target_position_w_m[0] - 2.0).abs() < 0.01);
    assert_eq!(s.q_rad[0], 0.0);
    assert_ne!(s.body_rpy_rad[0], 0.3);
    // Just within the margin is now, not the future.
    let t = t + DT_NS;
    let soon = t + uam_msgs::stamp::FUTURE_MARGIN_NS;
    e.on_joints(&joints(soon, [0.0, 0.2, 0.1, 0.0]), t);
    e.on_autopilot(&autopilot(soon, 0.0, 0.0), t);
    e.on_target(&pose(soon, [2.0, 0.0, 0.7], 0.0), t);
    let s = e.on_body(&pose(t, [0.0, 0.0, 1.0], 0.0), t);
    assert_eq!(e.counters.future, 3);
    assert!(!s.reasons().contains(InvalidReasons::FUTURE_STAMP));
    // The next correct samples are taken, none as out of order.
    let s = run(
        &mut e,
        soon + DT_NS,
        10,
        |_| [0.0, 0.0, 1.0],
        |_| [2.0, 0.0, 0.7],
    );
    assert_eq!(s.valid, 1, "reasons {:#x}", s.invalid_reasons);
    assert_eq!(s.q_rad[1], 0.2);
    assert_eq!(e.counters.out_of_order, 0);
}

#[test]
fn the_estimator_reports_an_error_while_it_has_no_mocap() {
    use uam_msgs::ServiceState;
    let mut e = estimator();
    let (state, detail) = e.health(1_000_000_000);
    assert_eq!(state, ServiceState::Error);
    assert_eq!(detail, "no mocap");
    let s = run(&mut e, 0, 60, |_| [0.0, 0.0, 1.0], |_| [2.0, 0.0, 0.7]);
    assert_eq!(s.valid, 1);
    let t_last = 59 * DT_NS;
    assert_eq!(e.health(t_last), (ServiceState::Ok, String::new()));
    // Mocap silent past its timeout (100 ms): an error again.
    assert_eq!(e.health(t_last + 90_000_000).0, ServiceState::Ok);
    assert_eq!(e.health(t_last + 150_000_000).0, ServiceState::Error);
    // Mocap that arrives but does not track the body: degraded, not an error.
    let t = t_last + 150_000_000;
    let mut m = pose(t, [0.0; 3], 0.0);
    m.tracked = 0;
    e.on_body(&m, t);
    let (state, detail) = e.health(t);
    assert_eq!(state, ServiceState::Degraded);
    assert!(detail.contains("body_stale"), "{detail}");
}

#[test]
fn after_the_grasp_the_target_follows_the_ee_and_its_staleness_is_not_fatal() {
    let mut e = estimator();
    let v = 0.1;
    run(&mut e, 0, 60, |t| [v * t, 0.0, 1.0], |_| [0.6, 0.0, 0.7]);
    // The gripper closes (the joint state reports it); the marker is hidden.
    let mut s = UamState::default();
    let t0 = 60 * DT_NS;
    let mut offset = [0.0; 3];
    for k in 0..60u64 {
        let t = t0 + k * DT_NS;
        let mut j = joints(t, [0.0, 0.2, 0.1, 0.0]);
        j.gripper_closed = 1;
        e.on_joints(&j, t);
        e.on_autopilot(&autopilot(t, 0.0, 0.0), t);
        if k < 2 {
            e.on_target(&pose(t, [0.6, 0.0, 0.7], 0.0), t);
        }
        s = e.on_body(&pose(t, [v * t as f64 * 1e-9, 0.0, 1.0], 0.0), t);
        if !s.reasons().contains(InvalidReasons::TARGET_STALE) {
            // The offset at the last state with a fresh target.
            offset = [0, 1, 2].map(|i| s.target_position_w_m[i] - s.ee_position_w_m[i]);
        }
        assert_eq!(s.valid, 1, "k {k}: reasons {:#x}", s.invalid_reasons);
    }
    // 0.5 s without the marker: stale, flagged, not fatal; the target moved with the EE.
    assert!(s.reasons().contains(InvalidReasons::TARGET_STALE));
    for (i, o) in offset.iter().enumerate() {
        let follows = s.ee_position_w_m[i] + o;
        assert!((s.target_position_w_m[i] - follows).abs() < 1e-9, "{s:?}");
    }
    assert!(s.target_position_w_m[0] > 0.6 + 0.03, "{s:?}");
    assert_eq!(s.target_velocity_w_mps, s.body_velocity_w_mps);
    let (state, detail) = e.health(t0 + 59 * DT_NS);
    assert_eq!(state, uam_msgs::ServiceState::Ok);
    assert!(detail.contains("target_stale"), "{detail}");
    // The gripper opens: a lost target is fatal again.
    let t = t0 + 60 * DT_NS;
    e.on_joints(&joints(t, [0.0, 0.2, 0.1, 0.0]), t);
    let s = e.on_body(&pose(t, [v * t as f64 * 1e-9, 0.0, 1.0], 0.0), t);
    assert_eq!(s.valid, 0);
    assert!(s.reasons().contains(InvalidReasons::TARGET_STALE));
}

#[test]
fn a_joint_whose_servo_stops_answering_makes_the_state_invalid_after_a_few_cycles() {
    let mut e = estimator();
    let t0 = 1_000_000_000;
    let s = run(&mut e, t0, 60, |_| [0.0, 0.0, 1.0], |_| [1.0, 0.0, 0.5]);
    assert_eq!(s.valid, 1, "{:#b}", s.invalid_reasons);
    let t = t0 + 60 * DT_NS;
    let budget = e_budget();
    // Servo 3 stops answering: the driver keeps publishing, freshly
    // stamped, with its bit clear and its last position.
    let mut k = 0;
    let mut first_invalid = None;
    while k < 20 {
        let tk = t + k * 10_000_000;
        let mut j = joints(tk, [0.0, 0.1, 0.2, 0.3]);
        j.servo_ok_mask = 0b1011;
        e.on_joints(&j, tk);
        e.on_target(&pose(tk, [1.0, 0.0, 0.5], 0.0), tk);
        e.on_autopilot(&autopilot(tk, 0.0, 0.0), tk);
        let s = e.on_body(&pose(tk, [0.0, 0.0, 1.0], 0.0), tk);
        if s.valid == 0 && first_invalid.is_none() {
            assert!(s.reasons().contains(InvalidReasons::JOINTS_STALE));
            first_invalid = Some(tk - t);
        }
        k += 1;
    }
    // One or two missed cycles are tolerated, a few are not.
    let after = first_invalid.expect("state went invalid");
    assert!(
        after > 10_000_000 && after <= budget + 10_000_000,
        "{after}"
    );
    // It answers again: valid at once.
    let tk = t + 20 * 10_000_000;
    e.on_joints(&joints(tk, [0.0, 0.1, 0.2, 0.3]), tk);
    e.on_target(&pose(tk, [1.0, 0.0, 0.5], 0.0), tk);
    e.on_autopilot(&autopilot(tk, 0.0, 0.0), tk);
    assert_eq!(e.on_body(&pose(tk, [0.0, 0.0, 1.0], 0.0), tk).valid, 1);
}

#[test]
fn a_joint_whose_servo_never_answered_is_never_taken_as_measured() {
    let mut e = estimator();
    let t0 = 1_000_000_000;
    for k in 0..60 {
        let t = t0 + k * DT_NS;
        let mut j = joints(t, [0.0; 4]);
        j.servo_ok_mask = 0b0111;
        e.on_joints(&j, t);
        e.on_target(&pose(t, [1.0, 0.0, 0.5], 0.0), t);
        e.on_autopilot(&autopilot(t, 0.0, 0.0), t);
        let s = e.on_body(&pose(t, [0.0, 0.0, 1.0], 0.0), t);
        assert_eq!(s.valid, 0);
        assert!(s.reasons().contains(InvalidReasons::JOINTS_STALE));
    }
}

fn e_budget() -> u64 {
    EstimatorParams::from_airframe(&Airframe::paper()).servo_live_budget_ns
}
