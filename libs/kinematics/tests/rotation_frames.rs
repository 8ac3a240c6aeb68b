//! Rotations, Euler angles, the Euler-rate map and frame conversions.

mod common;

use std::f64::consts::{FRAC_PI_2, PI};

use common::TestRng;
use nalgebra::{Matrix3, Vector3};
use uam_kinematics::frames::*;
use uam_kinematics::rotation::*;

fn mat_close(a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64) -> bool {
    (a - b).abs().max() < tol
}

fn random_rpy(rng: &mut TestRng) -> [f64; 3] {
    [
        rng.uniform(-PI, PI),
        rng.uniform(-1.5, 1.5),
        rng.uniform(-PI, PI),
    ]
}

#[test]
fn elementary_rotations_turn_axes_counter_clockwise() {
    let x = Vector3::x();
    let y = Vector3::y();
    assert!((rot_z(FRAC_PI_2) * x - y).norm() < 1e-15);
    assert!((rot_x(FRAC_PI_2) * y - Vector3::z()).norm() < 1e-15);
    assert!((rot_y(FRAC_PI_2) * Vector3::z() - x).norm() < 1e-15);
}

#[test]
fn rpy_matrix_is_z_y_x_product() {
    let rpy = [0.3, -0.4, 1.2];
    let r = rpy_to_matrix(rpy);
    let expected = rot_z(1.2) * rot_y(-0.4) * rot_x(0.3);
    assert!(mat_close(&r, &expected, 1e-15));
}

#[test]
fn rpy_round_trip_random() {
    let mut rng = TestRng::new(1);
    for _ in 0..500 {
        let rpy = random_rpy(&mut rng);
        let back = matrix_to_rpy(&rpy_to_matrix(rpy));
        for k in 0..3 {
            assert!(
                (wrap_angle(back[k] - rpy[k])).abs() < 1e-12,
                "{rpy:?} -> {back:?}"
            );
        }
    }
}

#[test]
fn rpy_from_matrix_is_robust_near_and_at_gimbal_lock() {
    for pitch in [
        FRAC_PI_2,
        -FRAC_PI_2,
        FRAC_PI_2 - 1e-7,
        -FRAC_PI_2 + 1e-9,
        FRAC_PI_2 - 1e-13,
    ] {
        let rpy = [0.7, pitch, -2.0];
        let r = rpy_to_matrix(rpy);
        let back = matrix_to_rpy(&r);
        assert!(back.iter().all(|v| v.is_finite()));
        // The rotation is reproduced even where the angles are not unique.
        assert!(
            mat_close(&rpy_to_matrix(back), &r, 1e-9),
            "pitch {pitch}: {back:?}"
        );
        assert!((back[1] - pitch).abs() < 1e-6);
    }
}

#[test]
fn euler_rate_map_matches_derivative_of_rotation() {
    // S(ω) = Ṙ Rᵀ with ω in the outer frame.
    let mut rng = TestRng::new(2);
    let h = 1e-6;
    for _ in 0..200 {
        let rpy = random_rpy(&mut rng);
        let rate = [
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        ];
        let plus: [f64; 3] = std::array::from_fn(|k| rpy[k] + h * rate[k]);
        let minus: [f64; 3] = std::array::from_fn(|k| rpy[k] - h * rate[k]);
        let rdot = (rpy_to_matrix(plus) - rpy_to_matrix(minus)) / (2.0 * h);
        let s = rdot * rpy_to_matrix(rpy).transpose();
        let omega_fd = Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)]);
        let omega = euler_rate_map(rpy) * Vector3::from(rate);
        assert!((omega - omega_fd).abs().max() < 1e-8);
    }
}

#[test]
fn euler_rate_inverse_is_exact_away_from_singularity() {
    let mut rng = TestRng::new(3);
    let settings = EulerInverseSettings::default();
    for _ in 0..200 {
        let rpy = random_rpy(&mut rng);
        let inv = euler_rate_map_inv(rpy, &settings);
        if rpy[1].cos().abs() >= settings.cos_pitch_threshold {
            assert!(!inv.near_singular);
            assert!(mat_close(
                &(inv.matrix * euler_rate_map(rpy)),
                &Matrix3::identity(),
                1e-12
            ));
        } else {
            assert!(inv.near_singular);
        }
    }
}

#[test]
fn euler_rate_inverse_is_damped_and_bounded_near_singularity() {
    let settings = EulerInverseSettings::default();
    let mut last_norm = 0.0;
    for pitch in [
        FRAC_PI_2 - 0.2,
        FRAC_PI_2 - 0.05,
        FRAC_PI_2 - 1e-4,
        FRAC_PI_2,
    ] {
        let inv = euler_rate_map_inv([0.1, pitch, 0.4], &settings);
        let norm = inv.matrix.norm();
        assert!(norm.is_finite());
        if pitch.cos() < settings.cos_pitch_threshold {
            assert!(inv.near_singular);
            // ‖(TᵀT + λ²I)⁻¹Tᵀ‖ ≤ 1/(2λ) per direction; well below 1/cos θ.
            assert!(norm < 1.0 / (2.0 * settings.max_damping) * 3.0_f64.sqrt() + 2.0);
        }
        last_norm = norm;
    }
    assert!(last_norm > 0.0);
    // Continuity across the threshold: just inside equals just outside.
    let c = settings.cos_pitch_threshold;
    let p_out = c.acos() - 1e-9;
    let p_in = c.acos() + 1e-9;
    let a = euler_rate_map_inv([0.0, p_out, 0.3], &settings);
    let b = euler_rate_map_inv([0.0, p_in, 0.3], &settings);
    assert!(!a.near_singular && b.near_singular);
    assert!(mat_close(&a.matrix, &b.matrix, 1e-5));
}

#[test]
fn wrap_angle_maps_into_half_open_interval() {
    assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
    assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
    assert!((wrap_angle(2.0 * PI + 0.1) - 0.1).abs() < 1e-12);
    assert!((wrap_angle(-0.1) + 0.1).abs() < 1e-15);
    let mut rng = TestRng::new(4);
    for _ in 0..1000 {
        let a = rng.uniform(-50.0, 50.0);
        let w = wrap_angle(a);
        assert!(w > -PI && w <= PI);
        let k = (a - w) / (2.0 * PI);
        assert!((k - k.round()).abs() < 1e-9);
    }
}

#[test]
fn enu_ned_and_flu_frd_known_vectors() {
    // East, north, up in ENU are east, north, down-negated in NED.
    assert_eq!(enu_to_ned([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]);
    assert_eq!(enu_to_ned([0.0, 1.0, 0.0]), [1.0, 0.0, 0.0]);
    assert_eq!(enu_to_ned([0.0, 0.0, 1.0]), [0.0, 0.0, -1.0]);
    assert_eq!(ned_to_enu([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0]);
    assert_eq!(flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0]);
    assert_eq!(frd_to_flu([1.0, -2.0, -3.0]), [1.0, 2.0, 3.0]);
    let v = [0.3, -1.7, 2.2];
    assert_eq!(ned_to_enu(enu_to_ned(v)), v);
    assert_eq!(frd_to_flu(flu_to_frd(v)), v);
}

#[test]
fn yaw_conversion_known_headings() {
    // Facing east: ENU yaw 0, NED yaw +90°. Facing north: ENU 90°, NED 0.
    assert!((yaw_enu_to_ned(0.0) - FRAC_PI_2).abs() < 1e-15);
    assert!(yaw_enu_to_ned(FRAC_PI_2).abs() < 1e-15);
    // Facing south-west: ENU −135° (= 225°), NED 225° → wrapped −135°.
    assert!((yaw_enu_to_ned(-0.75 * PI) - (-0.75 * PI)).abs() < 1e-12);
    // Facing west: ENU π, NED −90°.
    assert!((yaw_enu_to_ned(PI) + FRAC_PI_2).abs() < 1e-12);
    let mut rng = TestRng::new(5);
    for _ in 0..200 {
        let y = rng.uniform(-PI, PI);
        assert!(wrap_angle(yaw_ned_to_enu(yaw_enu_to_ned(y)) - y).abs() < 1e-12);
    }
}

#[test]
fn attitude_conversion_agrees_with_vector_conversions() {
    // R_ned_frd · flu_to_frd(v_b) must equal enu_to_ned(R_enu_flu · v_b).
    let mut rng = TestRng::new(6);
    for _ in 0..200 {
        let rpy = random_rpy(&mut rng);
        let r_enu = rpy_to_matrix(rpy);
        let rpy_ned = rpy_enu_flu_to_ned_frd(rpy);
        let r_ned = rpy_to_matrix(rpy_ned);
        let v = [
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        ];
        let lhs = r_ned * Vector3::from(flu_to_frd(v));
        let rhs = Vector3::from(enu_to_ned((r_enu * Vector3::from(v)).into()));
        assert!((lhs - rhs).norm() < 1e-12);
        // Closed form away from the gimbal lock: (φ, −θ, π/2 − ψ).
        assert!(wrap_angle(rpy_ned[0] - rpy[0]).abs() < 1e-9);
        assert!((rpy_ned[1] + rpy[1]).abs() < 1e-9);
        assert!(wrap_angle(rpy_ned[2] - yaw_enu_to_ned(rpy[2])).abs() < 1e-9);
        let back = rpy_ned_frd_to_enu_flu(rpy_ned);
        assert!(mat_close(&rpy_to_matrix(back), &r_enu, 1e-12));
    }
}

#[test]
fn quaternion_conversions_round_trip_and_agree_with_rpy() {
    let mut rng = TestRng::new(7);
    for _ in 0..200 {
        let rpy = random_rpy(&mut rng);
        let q = rpy_to_quat(rpy);
        assert!(q[0] >= 0.0);
        let n: f64 = q.iter().map(|v| v * v).sum();
        assert!((n - 1.0).abs() < 1e-12);
        assert!(mat_close(&quat_to_matrix(q), &rpy_to_matrix(rpy), 1e-12));
        let back = quat_to_rpy(q);
        assert!(mat_close(&rpy_to_matrix(back), &rpy_to_matrix(rpy), 1e-12));
        let q_ned = quat_enu_flu_to_ned_frd(q);
        assert!(mat_close(
            &quat_to_matrix(q_ned),
            &rpy_to_matrix(rpy_enu_flu_to_ned_frd(rpy)),
            1e-12
        ));
        assert!(mat_close(
            &quat_to_matrix(quat_ned_frd_to_enu_flu(q_ned)),
            &rpy_to_matrix(rpy),
            1e-12
        ));
    }
    // Known quaternion: yaw 90° about z is [cos 45°, 0, 0, sin 45°].
    let q = rpy_to_quat([0.0, 0.0, FRAC_PI_2]);
    assert!((q[0] - 0.5_f64.sqrt()).abs() < 1e-12 && (q[3] - 0.5_f64.sqrt()).abs() < 1e-12);
    // Level, facing north in ENU/FLU is level, facing north (yaw 0) in NED/FRD: identity.
    let q_ned = quat_enu_flu_to_ned_frd(rpy_to_quat([0.0, 0.0, FRAC_PI_2]));
    assert!((q_ned[0] - 1.0).abs() < 1e-12);
    // Degenerate input does not panic.
    assert_eq!(quat_to_matrix([0.0; 4]), Matrix3::identity());
    assert_eq!(
        quat_to_matrix([f64::NAN, 0.0, 0.0, 0.0]),
        Matrix3::identity()
    );
}
