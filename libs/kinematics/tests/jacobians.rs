//! Every Jacobian against central finite differences of its function at seeded
//! random configurations (max abs error < 1e-6), on the paper's UAM and on a
//! random 6-joint arm with offsets, twists, a tool and explicit CoG points.

mod common;

use std::f64::consts::PI;

use common::{TestRng, central_diff, central_diff_wrapped};
use nalgebra::{DMatrix, Matrix3};
use uam_kinematics::jacobian::controlled_columns;
use uam_kinematics::rotation::rpy_to_matrix;
use uam_kinematics::*;

const H: f64 = 1e-6;
const TOL: f64 = 1e-6;
const CONFIGS: usize = 200;

fn q_min() -> Vec<f64> {
    vec![0.0, -1.25, -1.0, -0.5]
}

fn q_max() -> Vec<f64> {
    vec![0.0, 1.25, 1.0, 0.5]
}

fn random_arm(rng: &mut TestRng, n: usize) -> UamModel {
    let links = (0..n)
        .map(|_| DhLink {
            theta_offset_rad: rng.uniform(-PI, PI),
            d_m: rng.uniform(-0.1, 0.1),
            a_m: rng.uniform(0.0, 0.2),
            alpha_rad: rng.uniform(-PI, PI),
        })
        .collect();
    UamModel {
        links,
        mount_xyz_m: [rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), -0.05],
        mount_rpy_rad: [
            rng.uniform(-PI, PI),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-PI, PI),
        ],
        tool_xyz_m: [0.03, -0.01, 0.02],
        link_mass_kg: (0..n).map(|_| rng.uniform(0.01, 0.3)).collect(),
        link_cog: LinkCog::InLinkFrame(
            (0..n)
                .map(|_| {
                    [
                        rng.uniform(-0.1, 0.1),
                        rng.uniform(-0.05, 0.05),
                        rng.uniform(-0.05, 0.05),
                    ]
                })
                .collect(),
        ),
    }
}

fn models() -> Vec<UamModel> {
    let mut rng = TestRng::new(42);
    vec![UamModel::paper(), random_arm(&mut rng, 6)]
}

fn random_q(rng: &mut TestRng, n: usize) -> Vec<f64> {
    (0..n).map(|_| rng.uniform(-1.6, 1.6)).collect()
}

fn random_body(rng: &mut TestRng) -> BodyPose {
    BodyPose {
        position: [
            rng.uniform(-3.0, 3.0),
            rng.uniform(-3.0, 3.0),
            rng.uniform(0.0, 3.0),
        ],
        rpy: [
            rng.uniform(-0.5, 0.5),
            rng.uniform(-0.5, 0.5),
            rng.uniform(-PI, PI),
        ],
    }
}

fn max_err(analytic: &DMatrix<f64>, numeric: &DMatrix<f64>) -> f64 {
    assert_eq!(analytic.shape(), numeric.shape());
    (analytic - numeric).abs().max()
}

fn fd_matrix<F: Fn(&[f64]) -> Vec<f64>>(
    f: &F,
    x: &[f64],
    cols: &[usize],
    angle_rows: &[usize],
) -> DMatrix<f64> {
    let rows = f(x).len();
    let mut m = DMatrix::zeros(rows, cols.len());
    for (c, &i) in cols.iter().enumerate() {
        let d = central_diff_wrapped(f, x, i, H, angle_rows);
        for r in 0..rows {
            m[(r, c)] = d[r];
        }
    }
    m
}

/// Angular velocity from the finite-difference rotation derivative: S(ω) = Ṙ Rᵀ.
fn omega_fd<F: Fn(&[f64]) -> Matrix3<f64>>(f: &F, x: &[f64], i: usize) -> [f64; 3] {
    let mut xp = x.to_vec();
    let mut xm = x.to_vec();
    xp[i] += H;
    xm[i] -= H;
    let rdot = (f(&xp) - f(&xm)) / (2.0 * H);
    let s = rdot * f(x).transpose();
    [s[(2, 1)], s[(0, 2)], s[(1, 0)]]
}

#[test]
fn arm_jacobian_matches_finite_differences() {
    let mut rng = TestRng::new(10);
    for model in models() {
        let n = model.n_joints();
        for _ in 0..CONFIGS {
            let q = random_q(&mut rng, n);
            let j = arm_jacobian_body(&model, &q).unwrap();
            let pos = |x: &[f64]| -> Vec<f64> {
                let e = arm_fk(&model, x).unwrap().ee.origin;
                vec![e.x, e.y, e.z]
            };
            let rot = |x: &[f64]| arm_fk(&model, x).unwrap().ee.rotation;
            let mut num = DMatrix::zeros(6, n);
            for c in 0..n {
                let d = central_diff(&pos, &q, c, H);
                let w = omega_fd(&rot, &q, c);
                for r in 0..3 {
                    num[(r, c)] = d[r];
                    num[(r + 3, c)] = w[r];
                }
            }
            let e = max_err(&j, &num);
            assert!(e < TOL, "arm Jacobian error {e} at q = {q:?}");
        }
    }
}

#[test]
fn ee_rate_jacobians_match_finite_differences() {
    let mut rng = TestRng::new(11);
    let settings = EulerInverseSettings::default();
    for model in models() {
        let n = model.n_joints();
        let mut tested = 0;
        while tested < CONFIGS {
            let body = random_body(&mut rng);
            let q = random_q(&mut rng, n);
            let jac = ee_jacobians(&model, &body, &q, &settings).unwrap();
            // Finite differences of Euler angles are ill-conditioned next to the
            // singularity; the damped rows are checked separately.
            if jac.ee_cos_pitch.abs() < 0.3 {
                assert!(
                    jac.ee_cos_pitch.abs() >= settings.cos_pitch_threshold
                        || jac.ee_euler_near_singular
                );
                continue;
            }
            tested += 1;
            assert!(!jac.ee_euler_near_singular);
            // z = [P_b, Θ_b, q] → x_e.
            let mut z: Vec<f64> = body.position.iter().chain(&body.rpy).copied().collect();
            z.extend_from_slice(&q);
            let f = |z: &[f64]| -> Vec<f64> {
                let b = BodyPose {
                    position: [z[0], z[1], z[2]],
                    rpy: [z[3], z[4], z[5]],
                };
                ee_pose_world(&model, &b, &z[6..]).unwrap().to_vec()
            };
            let all: Vec<usize> = (0..6 + n).collect();
            let num_full = fd_matrix(&f, &z, &all, &[3, 4, 5]);
            let e = max_err(&jac.full, &num_full);
            assert!(e < TOL, "full map error {e}");
            let num_c = fd_matrix(&f, &z, &controlled_columns(n), &[3, 4, 5]);
            assert_eq!(jac.j_c.shape(), (6, 4 + n));
            let e = max_err(&jac.j_c, &num_c);
            assert!(e < TOL, "J_c error {e}");
            let num_uc = fd_matrix(&f, &z, &[3, 4], &[3, 4, 5]);
            let e = max_err(&jac.j_uc, &num_uc);
            assert!(e < TOL, "J_uc error {e}");
            assert_eq!(jac.ee_pose.to_vec(), f(&z));
        }
    }
}

#[test]
fn twist_jacobians_match_finite_differences() {
    // [J_q T_b, J_a] maps [Ṗ_b, Θ̇_b, q̇] to the world twist of the EE (Eq. 2–4).
    let mut rng = TestRng::new(12);
    let settings = EulerInverseSettings::default();
    for model in models() {
        let n = model.n_joints();
        for _ in 0..CONFIGS {
            let body = random_body(&mut rng);
            let q = random_q(&mut rng, n);
            let jac = ee_jacobians(&model, &body, &q, &settings).unwrap();
            let mut z: Vec<f64> = body.position.iter().chain(&body.rpy).copied().collect();
            z.extend_from_slice(&q);
            let frame = |z: &[f64]| {
                let b = BodyPose {
                    position: [z[0], z[1], z[2]],
                    rpy: [z[3], z[4], z[5]],
                };
                ee_frame_world(&model, &b, &z[6..]).unwrap()
            };
            let t_b = uam_kinematics::rotation::euler_rate_map(body.rpy);
            for c in 0..6 + n {
                let pos = |z: &[f64]| -> Vec<f64> { frame(z).origin.iter().copied().collect() };
                let v = central_diff(&pos, &z, c, H);
                let w = omega_fd(&|z: &[f64]| frame(z).rotation, &z, c);
                let col: Vec<f64> = if c < 3 {
                    jac.j_q.column(c).iter().copied().collect()
                } else if c < 6 {
                    (jac.j_q.fixed_view::<6, 3>(0, 3) * t_b)
                        .column(c - 3)
                        .iter()
                        .copied()
                        .collect()
                } else {
                    jac.j_a.column(c - 6).iter().copied().collect()
                };
                for r in 0..3 {
                    assert!((col[r] - v[r]).abs() < TOL);
                    assert!((col[r + 3] - w[r]).abs() < TOL);
                }
                // twist_c: the same columns for ξ_c = [Ṗ_b, ψ̇_b, q̇].
                if let Some(k) = controlled_columns(n).iter().position(|&cc| cc == c) {
                    for r in 0..3 {
                        assert!((jac.twist_c[(r, k)] - v[r]).abs() < TOL);
                        assert!((jac.twist_c[(r + 3, k)] - w[r]).abs() < TOL);
                    }
                }
            }
        }
    }
}

#[test]
fn near_singular_ee_pitch_is_flagged_and_finite() {
    // q2 + q3 + q4 = 90° points the paper's gripper straight down.
    let model = UamModel::paper();
    let settings = EulerInverseSettings::default();
    for q4 in [0.5707963267948966, 0.56, 0.58] {
        let q = [0.0, 0.6, 0.4, q4];
        let jac = ee_jacobians(&model, &BodyPose::default(), &q, &settings).unwrap();
        assert!(jac.ee_euler_near_singular, "q = {q:?}");
        assert!(jac.full.iter().all(|v| v.is_finite()));
        assert!(jac.full.abs().max() < 100.0);
    }
    let jac = ee_jacobians(&model, &BodyPose::default(), &[0.0; 4], &settings).unwrap();
    assert!(!jac.ee_euler_near_singular);
}

#[test]
fn j_l_matches_finite_differences() {
    let mut rng = TestRng::new(13);
    let (lo, hi) = (q_min(), q_max());
    let mut active = 0;
    for _ in 0..CONFIGS {
        let q = random_q(&mut rng, 4);
        let j = j_l(&q, &lo, &hi).unwrap();
        assert_eq!(j.len(), 8);
        assert!(j.rows(0, 4).iter().all(|v| *v == 0.0));
        let f = |x: &[f64]| vec![sigma_l(x, &lo, &hi).unwrap()];
        for i in 0..4 {
            let d = central_diff(&f, &q, i, H)[0];
            assert!((j[4 + i] - d).abs() < TOL, "joint {i}: {} vs {d}", j[4 + i]);
        }
        if sigma_l(&q, &lo, &hi).unwrap() > 0.0 {
            active += 1;
        }
    }
    assert!(
        active > 50,
        "too few configurations outside the limits: {active}"
    );
}

#[test]
fn sigma_l_is_the_papers_piecewise_function() {
    let (lo, hi) = (q_min(), q_max());
    assert_eq!(sigma_l(&[0.0, 1.0, 0.0, 0.0], &lo, &hi).unwrap(), 0.0);
    // q2 = 1.45 is 0.2 above its limit, q4 = −0.6 is 0.1 below: (0.04 + 0.01)/4.
    let s = sigma_l(&[0.0, 1.45, 0.0, -0.6], &lo, &hi).unwrap();
    assert!((s - 0.05 / 4.0).abs() < 1e-15);
    let j = j_l(&[0.0, 1.45, 0.0, -0.6], &lo, &hi).unwrap();
    assert!((j[5] - 2.0 * 0.2 / 4.0).abs() < 1e-12);
    assert!((j[7] + 2.0 * 0.1 / 4.0).abs() < 1e-12);
    assert!((scalar_task_desired_rate(2.0, s) + 2.0 * s).abs() < 1e-15);
    assert!(sigma_l(&[0.0; 4], &[0.1; 4], &[0.0; 4]).is_err());
    assert!(sigma_l(&[0.0; 3], &lo, &hi).is_err());
}

#[test]
fn cog_jacobian_matches_finite_differences() {
    let mut rng = TestRng::new(14);
    for model in models() {
        let n = model.n_joints();
        for _ in 0..CONFIGS {
            let q = random_q(&mut rng, n);
            let (_, dp) = uam_kinematics::tasks::cog_body_with_jacobian(&model, &q).unwrap();
            let f = |x: &[f64]| cog_body_m(&model, x).unwrap().to_vec();
            let num = fd_matrix(&f, &q, &(0..n).collect::<Vec<_>>(), &[]);
            let e = max_err(&dp, &num);
            assert!(e < TOL, "CoG Jacobian error {e}");
        }
    }
}

#[test]
fn j_g_matches_finite_differences() {
    let mut rng = TestRng::new(15);
    for model in models() {
        let n = model.n_joints();
        for _ in 0..CONFIGS {
            let body = random_body(&mut rng);
            let q = random_q(&mut rng, n);
            let task = cog_task(&model, &body, &q).unwrap();
            assert_eq!(task.j_g.len(), 4 + n);
            // ξ = [P_b, ψ_b, q] with the body's roll and pitch held.
            let mut xi = body.position.to_vec();
            xi.push(body.rpy[2]);
            xi.extend_from_slice(&q);
            let f = |x: &[f64]| {
                let b = BodyPose {
                    position: [x[0], x[1], x[2]],
                    rpy: [body.rpy[0], body.rpy[1], x[3]],
                };
                vec![cog_task(&model, &b, &x[4..]).unwrap().sigma_g]
            };
            for i in 0..4 + n {
                let d = central_diff(&f, &xi, i, H)[0];
                assert!(
                    (task.j_g[i] - d).abs() < TOL,
                    "J_G[{i}]: {} vs {d}",
                    task.j_g[i]
                );
            }
            // σ_G from its definition (Eq. 14–15).
            let w = rpy_to_matrix(body.rpy) * nalgebra::Vector3::from(task.cog_body_m);
            assert!((task.sigma_g - (w.x * w.x + w.y * w.y)).abs() < 1e-15);
        }
    }
}

#[test]
fn ee_roll_row_vanishes_for_a_level_body() {
    // Joint 1 turns about the vertical, joints 2–4 about a horizontal axis normal
    // to the arm's plane: with φ_b = θ_b = 0 nothing in ξ_c rolls the gripper.
    let model = UamModel::paper();
    let settings = EulerInverseSettings::default();
    let mut rng = TestRng::new(16);
    for _ in 0..CONFIGS {
        let body = BodyPose::level([0.0, 1.0, 2.0], rng.uniform(-PI, PI));
        let q = [
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.25, 1.25),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-0.5, 0.5),
        ];
        let jac = ee_jacobians(&model, &body, &q, &settings).unwrap();
        if jac.ee_euler_near_singular {
            continue;
        }
        assert!(jac.j_c.row(3).abs().max() < 1e-12, "{}", jac.j_c.row(3));
    }
}

#[test]
fn hover_stretched_arm_jacobian_by_hand() {
    // q = 0, level, yaw 0: EE at body (0.391, 0, −0.127).
    let model = UamModel::paper();
    let jac = ee_jacobians(
        &model,
        &BodyPose::default(),
        &[0.0; 4],
        &EulerInverseSettings::default(),
    )
    .unwrap();
    let jc = &jac.j_c;
    // Body translation moves the EE one to one.
    for r in 0..3 {
        for c in 0..3 {
            assert!((jc[(r, c)] - if r == c { 1.0 } else { 0.0 }).abs() < 1e-12);
        }
    }
    // Yaw: ẏ_e = 0.391 ψ̇, ψ̇_e = ψ̇.
    assert!((jc[(1, 3)] - 0.391).abs() < 1e-12 && (jc[(5, 3)] - 1.0).abs() < 1e-12);
    // q̇1 turns the arm right about the downward base z: ẏ_e = −0.391, ψ̇_e = −1.
    assert!((jc[(1, 4)] + 0.391).abs() < 1e-12 && (jc[(5, 4)] + 1.0).abs() < 1e-12);
    // q̇2 swings down: ż_e = −0.391, pitch rate +1; q̇4: ż_e = −0.126.
    assert!((jc[(2, 5)] + 0.391).abs() < 1e-12 && (jc[(4, 5)] - 1.0).abs() < 1e-12);
    assert!((jc[(2, 7)] + 0.126).abs() < 1e-12 && (jc[(4, 7)] - 1.0).abs() < 1e-12);
    // The whole snapshot agrees with the parts.
    let snap = evaluate(
        &model,
        &BodyPose::default(),
        &[0.0; 4],
        &q_min(),
        &q_max(),
        &EulerInverseSettings::default(),
    )
    .unwrap();
    assert_eq!(snap.ee.j_c, jac.j_c);
    assert_eq!(snap.sigma_l, 0.0);
    assert!((snap.cog.horizontal_offset_m() - 0.18274).abs() < 1e-5);
}
