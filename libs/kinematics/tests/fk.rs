//! Forward kinematics and the CoG at hand-computed configurations of the paper's UAM.
//!
//! Geometry by hand (body FLU, arm base at (0, 0, −0.05) with base z pointing down):
//! link 1 (d = 0.077 along base z, α = 90°) puts frame 1 at body z = −0.127 with
//! its z axis along body +y; links 2–4 (a = 0.130, 0.135, 0.126) then lie in the
//! body x–z plane. At q = 0 the arm points along body +x and the end-effector is
//! at (0.391, 0, −0.127) m in the body.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Matrix3, Vector3};
use uam_kinematics::frames::wrap_angle;
use uam_kinematics::rotation::{rot_x, rpy_to_matrix};
use uam_kinematics::*;

fn close3(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (0..3).all(|k| (a[k] - b[k]).abs() < tol)
}

fn origins_body(model: &UamModel, q: &[f64]) -> Vec<[f64; 3]> {
    frame_origins_world(model, &BodyPose::default(), q).unwrap()
}

#[test]
fn stretched_arm_points_forward() {
    let m = UamModel::paper();
    let o = origins_body(&m, &[0.0; 4]);
    let expected = [
        [0.0, 0.0, 0.0],
        [0.0, 0.0, -0.05],
        [0.0, 0.0, -0.127],
        [0.130, 0.0, -0.127],
        [0.265, 0.0, -0.127],
        [0.391, 0.0, -0.127],
        [0.391, 0.0, -0.127],
    ];
    assert_eq!(o.len(), expected.len());
    for (got, want) in o.iter().zip(&expected) {
        assert!(close3(*got, *want, 1e-12), "{got:?} vs {want:?}");
    }
    // EE axes in the body: x forward, y down, z along body +y (= Rx(−π/2)).
    let fk = arm_fk(&m, &[0.0; 4]).unwrap();
    assert!((fk.ee.rotation - rot_x(-FRAC_PI_2)).abs().max() < 1e-12);
    let pose = ee_pose_world(&m, &BodyPose::default(), &[0.0; 4]).unwrap();
    assert!((pose[3] + FRAC_PI_2).abs() < 1e-12 && pose[4].abs() < 1e-12 && pose[5].abs() < 1e-12);
}

#[test]
fn positive_q2_swings_the_arm_down() {
    let m = UamModel::paper();
    let q2 = 0.5_f64;
    let o = origins_body(&m, &[0.0, q2, 0.0, 0.0]);
    let f2 = [0.130 * q2.cos(), 0.0, -0.127 - 0.130 * q2.sin()];
    assert!(close3(o[3], f2, 1e-12));
    let ee = [0.391 * q2.cos(), 0.0, -0.127 - 0.391 * q2.sin()];
    assert!(close3(o[6], ee, 1e-12));
    // EE pitch equals the arm's inclination below the horizontal.
    let pose = ee_pose_world(&m, &BodyPose::default(), &[0.0, 0.2, 0.2, 0.1]).unwrap();
    assert!((pose[4] - 0.5).abs() < 1e-12);
    // q2 = 90°: the arm hangs straight down.
    let o = origins_body(&m, &[0.0, FRAC_PI_2, 0.0, 0.0]);
    assert!(close3(o[6], [0.0, 0.0, -0.127 - 0.391], 1e-12));
    // Joints 3 and 4 bend the same way: q3 = 90° from stretched.
    let o = origins_body(&m, &[0.0, 0.0, FRAC_PI_2, 0.0]);
    assert!(close3(o[6], [0.130, 0.0, -0.127 - 0.261], 1e-12));
}

#[test]
fn positive_q1_turns_the_arm_to_the_right() {
    // Joint 1 turns about base z, which points down: +q1 turns forward into −y (right).
    let m = UamModel::paper();
    let o = origins_body(&m, &[FRAC_PI_2, 0.0, 0.0, 0.0]);
    assert!(close3(o[6], [0.0, -0.391, -0.127], 1e-12));
}

#[test]
fn end_effector_in_world_follows_body_pose() {
    let m = UamModel::paper();
    let body = BodyPose::level([1.0, 2.0, 3.0], FRAC_PI_2);
    let pose = ee_pose_world(&m, &body, &[0.0; 4]).unwrap();
    assert!(close3(
        [pose[0], pose[1], pose[2]],
        [1.0, 2.391, 2.873],
        1e-12
    ));
    assert!(wrap_angle(pose[5] - FRAC_PI_2).abs() < 1e-12);
    // General body attitude: P_e = P_b + R_b p_eb, R_e = R_b R_eb (Eq. 1).
    let body = BodyPose {
        position: [0.5, -1.0, 2.0],
        rpy: [0.2, -0.3, 2.5],
    };
    let q = [0.3, 0.6, -0.4, 0.2];
    let arm = arm_fk(&m, &q).unwrap();
    let r_b = rpy_to_matrix(body.rpy);
    let p = Vector3::from(body.position) + r_b * arm.ee.origin;
    let f = ee_frame_world(&m, &body, &q).unwrap();
    assert!((f.origin - p).norm() < 1e-12);
    assert!((f.rotation - r_b * arm.ee.rotation).abs().max() < 1e-12);
    let pose = f.pose6();
    assert!(
        (rpy_to_matrix([pose[3], pose[4], pose[5]]) - f.rotation)
            .abs()
            .max()
            < 1e-12
    );
}

#[test]
fn tool_offset_extends_the_last_link() {
    let mut m = UamModel::paper();
    m.tool_xyz_m = [0.05, 0.0, 0.0];
    let o = origins_body(&m, &[0.0; 4]);
    assert!(close3(o[5], [0.391, 0.0, -0.127], 1e-12));
    assert!(close3(o[6], [0.441, 0.0, -0.127], 1e-12));
}

#[test]
fn mount_rotation_is_rx_pi() {
    let m = UamModel::paper();
    let fk = arm_fk(&m, &[0.0; 4]).unwrap();
    let rx_pi = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    assert!((fk.base.rotation - rx_pi).abs().max() < 1e-15);
}

#[test]
fn bad_input_is_an_error() {
    let m = UamModel::paper();
    assert!(matches!(
        arm_fk(&m, &[0.0; 3]),
        Err(KinematicsError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        arm_fk(&m, &[0.0, f64::NAN, 0.0, 0.0]),
        Err(KinematicsError::NonFinite(_))
    ));
    let body = BodyPose {
        position: [f64::INFINITY, 0.0, 0.0],
        rpy: [0.0; 3],
    };
    assert!(ee_pose_world(&m, &body, &[0.0; 4]).is_err());
    let mut bad = UamModel::paper();
    bad.link_mass_kg.pop();
    assert!(cog_body_m(&bad, &[0.0; 4]).is_err());
    let mut empty = UamModel::paper();
    empty.links.clear();
    assert!(empty.validate().is_err());
}

#[test]
fn cog_offset_at_stretched_arm_is_0_183_m() {
    // By hand: link CoGs at x = 0, 0.065, 0.1975, 0.328 m;
    // (0.12·0.065 + 0.10·0.1975 + 0.15·0.328) / 0.42 = 0.18274 m.
    let m = UamModel::paper();
    let cog = cog_body_m(&m, &[0.0; 4]).unwrap();
    let by_hand = (0.12 * 0.065 + 0.10 * 0.1975 + 0.15 * 0.328) / 0.42;
    assert!((cog[0] - by_hand).abs() < 1e-12);
    assert!(cog[1].abs() < 1e-15);
    let z_by_hand = (0.05 * -0.0885 + (0.12 + 0.10 + 0.15) * -0.127) / 0.42;
    assert!((cog[2] - z_by_hand).abs() < 1e-12);
    let off = horizontal_cog_offset_m(&m, &BodyPose::default(), &[0.0; 4]).unwrap();
    assert!((off - 0.183).abs() < 5e-4, "offset {off}");
}

#[test]
fn cog_offset_below_1_mm_near_folded_posture() {
    let m = UamModel::paper();
    let body = BodyPose::level([0.0; 3], 0.7);
    let off = horizontal_cog_offset_m(&m, &body, &[0.0, 1.24, 0.62, 0.33]).unwrap();
    assert!(off < 1e-3, "offset {off}");
}

#[test]
fn with_ee_pitch_held_the_best_cog_offset_is_about_0_109_m() {
    // With q1 = 0 the EE pitch is q2 + q3 + q4; holding it at its q = 0 value
    // means q4 = −(q2 + q3). Search the joint limits of Table II on a grid.
    let m = UamModel::paper();
    let body = BodyPose::default();
    let mut best = f64::INFINITY;
    let steps = 150;
    for i in 0..=steps {
        let q2 = -1.25 + 2.5 * i as f64 / steps as f64;
        for j in 0..=steps {
            let q3 = -1.0 + 2.0 * j as f64 / steps as f64;
            let q4 = -(q2 + q3);
            if q4.abs() > 0.5 {
                continue;
            }
            let off = horizontal_cog_offset_m(&m, &body, &[0.0, q2, q3, q4]).unwrap();
            best = best.min(off);
        }
    }
    assert!((best - 0.109).abs() < 1.5e-3, "best offset {best}");
}

#[test]
fn stretched_arm_is_a_stationary_point_of_sigma_g() {
    let m = UamModel::paper();
    let task = cog_task(&m, &BodyPose::default(), &[0.0; 4]).unwrap();
    assert!(task.sigma_g > 0.03);
    assert!(task.j_g.iter().all(|v| v.abs() < 1e-15), "{:?}", task.j_g);
}
