//! The end-effector task's desired rate and the hard joint-limit mode.

mod common;

use std::f64::consts::PI;

use common::TestRng;
use nalgebra::DMatrix;
use uam_kinematics::tasks::ee_task_rhs;
use uam_kinematics::*;

const K1: [f64; 6] = [1.1, 1.1, 1.1, 0.0, 0.5, 2.0];

#[test]
fn ee_desired_rate_is_gain_times_error_plus_feed_forward() {
    let x_e = [1.0, 2.0, 3.0, 0.1, 0.2, 0.3];
    let x_t = [1.1, 1.8, 3.0, 0.5, 0.1, 0.4];
    let xdot_t = [0.05, 0.0, -0.1, 0.0, 0.0, 0.2];
    let r = ee_desired_rate(&x_t, &xdot_t, &x_e, &K1);
    let expected = [
        1.1 * 0.1 + 0.05,
        1.1 * -0.2,
        -0.1,
        0.0,
        0.5 * -0.1,
        2.0 * 0.1 + 0.2,
    ];
    for k in 0..6 {
        assert!(
            (r[k] - expected[k]).abs() < 1e-12,
            "{k}: {} vs {}",
            r[k],
            expected[k]
        );
    }
}

#[test]
fn ee_orientation_error_is_wrapped() {
    // Target yaw just past −π from a current yaw just below +π: 0.2 rad the short way.
    let x_e = [0.0, 0.0, 0.0, 0.0, 0.0, PI - 0.1];
    let x_t = [0.0, 0.0, 0.0, 0.0, 0.0, -PI + 0.1];
    let r = ee_desired_rate(&x_t, &[0.0; 6], &x_e, &K1);
    assert!((r[5] - 2.0 * 0.2).abs() < 1e-12);
    // Positions are not wrapped.
    let r = ee_desired_rate(&[10.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.0; 6], &[0.0; 6], &K1);
    assert!((r[0] - 11.0).abs() < 1e-12);
}

#[test]
fn ee_task_rhs_subtracts_uncontrolled_motion() {
    let j_uc = DMatrix::from_fn(6, 2, |r, c| (r + 2 * c) as f64);
    let rhs = ee_task_rhs(&[1.0; 6], &j_uc, [0.5, -1.0]).unwrap();
    for (r, v) in rhs.iter().enumerate() {
        let expected = 1.0 - (r as f64 * 0.5 - (r + 2) as f64);
        assert!((v - expected).abs() < 1e-12);
    }
    assert!(ee_task_rhs(&[1.0; 6], &DMatrix::zeros(6, 3), [0.0; 2]).is_err());
}

fn paper_limits() -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    (
        vec![0.0, -1.25, -1.0, -0.5],
        vec![0.0, 1.25, 1.0, 0.5],
        vec![0.0, -0.45, -0.3, -0.15],
        vec![0.0, 0.45, 0.3, 0.15],
    )
}

#[test]
fn hard_limits_match_the_formula_inside_the_limits() {
    let (lo, hi, vlo, vhi) = paper_limits();
    let dt = 0.01;
    // q2 = 1.248 is 0.002 rad below its limit: at most 0.2 rad/s up.
    let q = [0.0, 1.248, 0.0, -0.4995];
    let b = joint_limit_rate_bounds(&q, &lo, &hi, &vlo, &vhi, dt, 1.0).unwrap();
    assert!((b.upper[1] - 0.2).abs() < 1e-9);
    assert!((b.lower[1] + 0.45).abs() < 1e-12);
    assert!((b.lower[3] + 0.05).abs() < 1e-9);
    assert!((b.upper[3] - 0.15).abs() < 1e-12);
    assert_eq!((b.lower[0], b.upper[0]), (0.0, 0.0));
    assert_eq!((b.lower[2], b.upper[2]), (-0.3, 0.3));
    // A gain halves the position-derived part.
    let b = joint_limit_rate_bounds(&q, &lo, &hi, &vlo, &vhi, dt, 0.5).unwrap();
    assert!((b.upper[1] - 0.1).abs() < 1e-9);
}

#[test]
fn outside_a_limit_only_the_way_back_is_allowed() {
    let (lo, hi, vlo, vhi) = paper_limits();
    let q = [0.01, 1.3, -1.1, 0.0];
    let b = joint_limit_rate_bounds(&q, &lo, &hi, &vlo, &vhi, 0.01, 1.0).unwrap();
    // Locked joint 1 pushed off its limit by noise stays locked.
    assert_eq!((b.lower[0], b.upper[0]), (0.0, 0.0));
    // q2 above its upper limit: may go down, not up.
    assert_eq!(b.upper[1], 0.0);
    assert!((b.lower[1] + 0.45).abs() < 1e-12);
    // q3 below its lower limit: may go up, not down.
    assert_eq!(b.lower[2], 0.0);
    assert!((b.upper[2] - 0.3).abs() < 1e-12);
}

#[test]
fn a_joint_never_crosses_its_limit_under_any_admissible_rate() {
    let (lo, hi, vlo, vhi) = paper_limits();
    let dt = 0.01;
    let mut rng = TestRng::new(21);
    for _ in 0..2000 {
        let q: Vec<f64> = (0..4)
            .map(|i| rng.uniform(lo[i] - 0.05, hi[i] + 0.05))
            .collect();
        let gain = rng.uniform(0.05, 1.0);
        let b = joint_limit_rate_bounds(&q, &lo, &hi, &vlo, &vhi, dt, gain).unwrap();
        for i in 0..4 {
            assert!(b.lower[i] <= b.upper[i]);
            assert!(b.lower[i] >= vlo[i] - 1e-15 && b.upper[i] <= vhi[i] + 1e-15);
            for v in [b.lower[i], b.upper[i], rng.uniform(b.lower[i], b.upper[i])] {
                let next = q[i] + v * dt;
                if (lo[i]..=hi[i]).contains(&q[i]) {
                    assert!(next >= lo[i] - 1e-12 && next <= hi[i] + 1e-12);
                } else {
                    // Outside: never further out.
                    let dist = |x: f64| (lo[i] - x).max(x - hi[i]).max(0.0);
                    assert!(dist(next) <= dist(q[i]) + 1e-12);
                }
            }
        }
    }
}

#[test]
fn a_velocity_box_that_excludes_zero_yields_to_the_position_limit() {
    // Box demands at least +0.2 rad/s, but the joint is 0.001 rad below its upper limit.
    let b = joint_limit_rate_bounds(&[0.999], &[-1.0], &[1.0], &[0.2], &[0.5], 0.01, 1.0).unwrap();
    assert!((b.lower[0] - 0.1).abs() < 1e-9 && (b.upper[0] - 0.1).abs() < 1e-9);
}

#[test]
fn hard_limit_bad_input_is_an_error() {
    let (lo, hi, vlo, vhi) = paper_limits();
    let q = [0.0; 4];
    assert!(joint_limit_rate_bounds(&q, &lo, &hi, &vlo, &vhi, 0.0, 1.0).is_err());
    assert!(joint_limit_rate_bounds(&q, &lo, &hi, &vlo, &vhi, 0.01, 0.0).is_err());
    assert!(joint_limit_rate_bounds(&q, &lo, &hi, &vlo, &vhi, 0.01, 1.5).is_err());
    assert!(joint_limit_rate_bounds(&q[..3], &lo, &hi, &vlo, &vhi, 0.01, 1.0).is_err());
    assert!(joint_limit_rate_bounds(&q, &hi, &lo, &vlo, &vhi, 0.01, 1.0).is_err());
    assert!(joint_limit_rate_bounds(&q, &lo, &hi, &vhi, &vlo, 0.01, 1.0).is_err());
    let nan = [f64::NAN, 0.0, 0.0, 0.0];
    assert!(joint_limit_rate_bounds(&nan, &lo, &hi, &vlo, &vhi, 0.01, 1.0).is_err());
}
