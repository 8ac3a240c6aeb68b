//! Jacobians of the end-effector: the arm's geometric Jacobian (Eq. 3), the
//! body and arm contributions `J_q`, `J_a` (Eq. 2–4) and the Euler-rate maps
//! `J_c`, `J_uc` of Eq. 5–6.

use nalgebra::{DMatrix, Matrix6, Vector3};

use crate::KinematicsError;
use crate::fk::{ArmFk, BodyPose, arm_fk, check_body};
use crate::model::UamModel;
use crate::rotation::{EulerInverseSettings, euler_rate_map, euler_rate_map_inv, skew};

/// Column indices of `ξ_c = [Ṗ_b, ψ̇_b, q̇]` in the full vector `[Ṗ_b, Θ̇_b, q̇]`.
pub fn controlled_columns(n_joints: usize) -> Vec<usize> {
    [0, 1, 2, 5].into_iter().chain(6..6 + n_joints).collect()
}

/// Column indices of `ξ_uc = [φ̇_b, θ̇_b]` in the full vector `[Ṗ_b, Θ̇_b, q̇]`.
pub const UNCONTROLLED_COLUMNS: [usize; 2] = [3, 4];

/// The arm's geometric Jacobian `J_eb^b` (6×n) in the body frame at the end-effector:
/// `[Ṗ_eb^b; ω_eb^b] = J q̇`. Column `j` is `[z_{j−1} × (p_e − o_{j−1}); z_{j−1}]`.
pub fn arm_jacobian_body(model: &UamModel, q: &[f64]) -> Result<DMatrix<f64>, KinematicsError> {
    Ok(arm_jacobian_from_fk(&arm_fk(model, q)?))
}

/// [`arm_jacobian_body`] from an already computed forward kinematics.
pub fn arm_jacobian_from_fk(fk: &ArmFk) -> DMatrix<f64> {
    let n = fk.links.len();
    let p_e = fk.ee.origin;
    let mut j = DMatrix::zeros(6, n);
    for col in 0..n {
        let prev = if col == 0 {
            &fk.base
        } else {
            &fk.links[col - 1]
        };
        let z = prev.rotation.column(2).into_owned();
        let lin = z.cross(&(p_e - prev.origin));
        for r in 0..3 {
            j[(r, col)] = lin[r];
            j[(r + 3, col)] = z[r];
        }
    }
    j
}

/// `J_q` of Eq. 4: `[[I, −S(R_b^w P_eb^b)], [0, I]]`, the end-effector twist due to the body twist.
pub fn body_twist_map(r_eb_world: &Vector3<f64>) -> Matrix6<f64> {
    let mut m = Matrix6::identity();
    m.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-skew(r_eb_world)));
    m
}

/// The end-effector Jacobians at one configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct EeJacobians {
    /// End-effector pose `x_e = [P_e, Θ_e]` in the world.
    pub ee_pose: [f64; 6],
    /// `J_q` (6×6), Eq. 4 (world twist of the EE from the world twist of the body).
    pub j_q: Matrix6<f64>,
    /// `J_a = diag(R_b^w, R_b^w) J_eb^b` (6×n), Eq. 4.
    pub j_a: DMatrix<f64>,
    /// `ẋ_e = full · [Ṗ_b, Θ̇_b, q̇]`: `T_e⁻¹ [J_q T_b, J_a]`, 6×(6+n), Eq. 5.
    pub full: DMatrix<f64>,
    /// Columns of `full` for `ξ_c = [Ṗ_b, ψ̇_b, q̇]`, 6×(4+n), Eq. 6.
    pub j_c: DMatrix<f64>,
    /// Columns of `full` for `ξ_uc = [φ̇_b, θ̇_b]`, 6×2, Eq. 6.
    pub j_uc: DMatrix<f64>,
    /// World twist `[Ṗ_e; ω_e]` of the EE per unit of `ξ_c`, 6×(4+n): `j_c`
    /// before the Euler-rate map, defined at every pitch (no `T_e⁻¹`).
    pub twist_c: DMatrix<f64>,
    /// `cos` of the end-effector pitch at which `T_e` was inverted.
    pub ee_cos_pitch: f64,
    /// True when the end-effector pitch is near ±90° and `T_e⁻¹` was damped; the
    /// orientation rows are then approximate.
    pub ee_euler_near_singular: bool,
    /// True when the body pitch is near ±90° (`T_b` is then rank deficient, but
    /// only `T_b` itself, not its inverse, is used here).
    pub body_euler_near_singular: bool,
}

impl Default for EeJacobians {
    /// Empty matrices, sized by the first [`ee_jacobians_from_fk`].
    fn default() -> Self {
        Self {
            ee_pose: [0.0; 6],
            j_q: Matrix6::zeros(),
            j_a: DMatrix::zeros(0, 0),
            full: DMatrix::zeros(0, 0),
            j_c: DMatrix::zeros(0, 0),
            j_uc: DMatrix::zeros(0, 0),
            twist_c: DMatrix::zeros(0, 0),
            ee_cos_pitch: 1.0,
            ee_euler_near_singular: false,
            body_euler_near_singular: false,
        }
    }
}

/// Gives `m` the shape `rows × cols`, allocating only when the shape changes.
pub(crate) fn ensure_shape(m: &mut DMatrix<f64>, rows: usize, cols: usize) {
    if m.shape() != (rows, cols) {
        *m = DMatrix::zeros(rows, cols);
    }
}

/// All end-effector Jacobians at body pose `body` and joint positions `q`.
pub fn ee_jacobians(
    model: &UamModel,
    body: &BodyPose,
    q: &[f64],
    settings: &EulerInverseSettings,
) -> Result<EeJacobians, KinematicsError> {
    check_body(body)?;
    let fk = arm_fk(model, q)?;
    let mut out = EeJacobians::default();
    ee_jacobians_from_fk(body, &fk, settings, &mut out)?;
    Ok(out)
}

/// [`ee_jacobians`] from an already computed forward kinematics, into
/// `out`: no allocation once `out` has held this arm's sizes.
pub fn ee_jacobians_from_fk(
    body: &BodyPose,
    fk: &ArmFk,
    settings: &EulerInverseSettings,
    out: &mut EeJacobians,
) -> Result<(), KinematicsError> {
    check_body(body)?;
    let n = fk.links.len();
    let bf = body.frame();
    let r_b = bf.rotation;
    let ee = bf.compose(&fk.ee);
    let ee_pose = ee.pose6();

    // J_a = diag(R_b, R_b) J_eb^b, column by column (Eq. 3-4).
    ensure_shape(&mut out.j_a, 6, n);
    let p_e = fk.ee.origin;
    for col in 0..n {
        let prev = if col == 0 {
            &fk.base
        } else {
            &fk.links[col - 1]
        };
        let z: Vector3<f64> = prev.rotation.column(2).into_owned();
        let lin = r_b * z.cross(&(p_e - prev.origin));
        let ang = r_b * z;
        for r in 0..3 {
            out.j_a[(r, col)] = lin[r];
            out.j_a[(r + 3, col)] = ang[r];
        }
    }

    let j_q = body_twist_map(&(r_b * fk.ee.origin));
    let t_b = euler_rate_map(body.rpy);
    let t_e_inv = euler_rate_map_inv([ee_pose[3], ee_pose[4], ee_pose[5]], settings);
    let body_cos = body.rpy[1].cos();
    let jq_tb = j_q.fixed_view::<6, 3>(0, 3) * t_b;

    // Twist of the EE per unit of [Ṗ_b, Θ̇_b, q̇]: [J_q T_b, J_a]; `full`
    // maps its angular rows through T_e⁻¹. Controlled columns: 0, 1, 2, 5, 6...
    ensure_shape(&mut out.full, 6, 6 + n);
    ensure_shape(&mut out.j_c, 6, 4 + n);
    ensure_shape(&mut out.twist_c, 6, 4 + n);
    ensure_shape(&mut out.j_uc, 6, 2);
    for c in 0..6 + n {
        let mut tw = [0.0; 6];
        for (r, v) in tw.iter_mut().enumerate() {
            *v = match c {
                0..3 => j_q[(r, c)],
                3..6 => jq_tb[(r, c - 3)],
                _ => out.j_a[(r, c - 6)],
            };
        }
        let ang = t_e_inv.matrix * Vector3::new(tw[3], tw[4], tw[5]);
        let f = [tw[0], tw[1], tw[2], ang[0], ang[1], ang[2]];
        for (r, v) in f.iter().enumerate() {
            out.full[(r, c)] = *v;
        }
        let controlled = match c {
            0..3 => Some(c),
            5 => Some(3),
            3 | 4 => None,
            _ => Some(c - 2),
        };
        match controlled {
            Some(k) => {
                for (r, (v, t)) in f.iter().zip(&tw).enumerate() {
                    out.j_c[(r, k)] = *v;
                    out.twist_c[(r, k)] = *t;
                }
            }
            None => {
                for (r, v) in f.iter().enumerate() {
                    out.j_uc[(r, c - 3)] = *v;
                }
            }
        }
    }
    out.ee_pose = ee_pose;
    out.j_q = j_q;
    out.ee_cos_pitch = t_e_inv.cos_pitch;
    out.ee_euler_near_singular = t_e_inv.near_singular;
    out.body_euler_near_singular = body_cos.abs() < settings.cos_pitch_threshold;
    Ok(())
}
