//! The paper's three tasks (Section III): end-effector tracking (Eq. 7–8),
//! joint-limit avoidance (Eq. 9–12) and CoG alignment (Eq. 13–18).
//!
//! Task Jacobians are with respect to `ξ_c = [Ṗ_b (3), ψ̇_b, q̇ (n)]`.

use nalgebra::{DMatrix, DVector, Matrix2x3, Vector2, Vector3};

use crate::KinematicsError;
use crate::fk::{ArmFk, BodyPose, arm_fk, check_body, check_q};
use crate::frames::wrap_angle;
use crate::model::UamModel;
use crate::rotation::rpy_to_matrix;

fn check_len(what: &'static str, v: &[f64], n: usize) -> Result<(), KinematicsError> {
    if v.len() != n {
        return Err(KinematicsError::DimensionMismatch {
            what,
            expected: n,
            got: v.len(),
        });
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(KinematicsError::NonFinite(what));
    }
    Ok(())
}

fn check_limits(q: &[f64], q_min: &[f64], q_max: &[f64]) -> Result<(), KinematicsError> {
    let n = q.len();
    check_len("q", q, n)?;
    check_len("q_min", q_min, n)?;
    check_len("q_max", q_max, n)?;
    if let Some(i) = (0..n).find(|&i| q_min[i] > q_max[i]) {
        return Err(KinematicsError::InvalidLimits { joint: i });
    }
    Ok(())
}

/// Desired end-effector rate, Eq. 8: `ẋ_e,d = K1 (x_t − x_e) + ẋ_t`, `K1` diagonal.
///
/// Poses are `[x, y, z, roll, pitch, yaw]`; the three orientation errors are
/// wrapped to `(−π, π]` so a target across ±π is approached the short way.
pub fn ee_desired_rate(
    x_t: &[f64; 6],
    xdot_t: &[f64; 6],
    x_e: &[f64; 6],
    k1_diag: &[f64; 6],
) -> [f64; 6] {
    let mut out = [0.0; 6];
    for i in 0..6 {
        let mut e = x_t[i] - x_e[i];
        if i >= 3 {
            e = wrap_angle(e);
        }
        out[i] = k1_diag[i] * e + xdot_t[i];
    }
    out
}

/// Right-hand side of Eq. 7: `ẋ_e,d − J_uc ξ̇_uc` (6 entries).
pub fn ee_task_rhs(
    xdot_d: &[f64; 6],
    j_uc: &DMatrix<f64>,
    xi_uc_dot: [f64; 2],
) -> Result<[f64; 6], KinematicsError> {
    if j_uc.nrows() != 6 {
        return Err(KinematicsError::DimensionMismatch {
            what: "J_uc rows",
            expected: 6,
            got: j_uc.nrows(),
        });
    }
    if j_uc.ncols() != 2 {
        return Err(KinematicsError::DimensionMismatch {
            what: "J_uc columns",
            expected: 2,
            got: j_uc.ncols(),
        });
    }
    let corr = j_uc * Vector2::from(xi_uc_dot);
    let mut out = *xdot_d;
    for (o, c) in out.iter_mut().zip(corr.iter()) {
        *o -= c;
    }
    Ok(out)
}

/// `l_i(q_i)` of Eq. 9 with `n` joints: `(q−q̲)²/n` below, 0 inside, `(q̄−q)²/n` above.
fn l_i(q: f64, lo: f64, hi: f64, n: f64) -> (f64, f64) {
    if q <= lo {
        ((q - lo).powi(2) / n, 2.0 * (q - lo) / n)
    } else if q >= hi {
        ((hi - q).powi(2) / n, 2.0 * (q - hi) / n)
    } else {
        (0.0, 0.0)
    }
}

/// `σ_L` of Eq. 9.
pub fn sigma_l(q: &[f64], q_min: &[f64], q_max: &[f64]) -> Result<f64, KinematicsError> {
    check_limits(q, q_min, q_max)?;
    let n = q.len() as f64;
    Ok((0..q.len())
        .map(|i| l_i(q[i], q_min[i], q_max[i], n).0)
        .sum())
}

/// `J_L = [0_{1×4}, ∂l_1/∂q_1, …, ∂l_n/∂q_n]` of Eq. 10 (`4 + n` entries).
pub fn j_l(q: &[f64], q_min: &[f64], q_max: &[f64]) -> Result<DVector<f64>, KinematicsError> {
    let mut j = DVector::zeros(4 + q.len());
    j_l_into(q, q_min, q_max, &mut j)?;
    Ok(j)
}

/// [`j_l`] into `out`, allocating only when its length changes.
pub fn j_l_into(
    q: &[f64],
    q_min: &[f64],
    q_max: &[f64],
    out: &mut DVector<f64>,
) -> Result<(), KinematicsError> {
    check_limits(q, q_min, q_max)?;
    let n = q.len();
    if out.len() != 4 + n {
        *out = DVector::zeros(4 + n);
    }
    out.fill(0.0);
    for i in 0..n {
        out[4 + i] = l_i(q[i], q_min[i], q_max[i], n as f64).1;
    }
    Ok(())
}

/// Desired rate of a scalar task driven to zero, Eq. 12 and Eq. 18: `−K σ`.
pub fn scalar_task_desired_rate(gain: f64, sigma: f64) -> f64 {
    -gain * sigma
}

/// The arm's centre of gravity and the CoG-alignment task at one configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct CogTask {
    /// `ᵇp_G` of Eq. 13, metres, in the body frame.
    pub cog_body_m: [f64; 3],
    /// `ʷp_Gxy` of Eq. 14, metres: the horizontal world offset of the CoG from the body origin.
    pub cog_offset_world_xy_m: [f64; 2],
    /// `σ_G = |ʷp_Gxy|²` of Eq. 15, m².
    pub sigma_g: f64,
    /// `J_G` of Eq. 16 (`4 + n` entries, w.r.t. `ξ_c`); zero for `Ṗ_b`.
    pub j_g: DVector<f64>,
}

impl CogTask {
    /// Horizontal CoG offset `|ʷp_Gxy|`, metres.
    pub fn horizontal_offset_m(&self) -> f64 {
        self.sigma_g.sqrt()
    }
}

/// `ᵇp_G` (Eq. 13) and its derivative w.r.t. `q` (3×n), both in the body frame.
pub fn cog_body_with_jacobian(
    model: &UamModel,
    q: &[f64],
) -> Result<(Vector3<f64>, DMatrix<f64>), KinematicsError> {
    model.validate()?;
    let fk = arm_fk(model, q)?;
    let mut dp = DMatrix::zeros(3, q.len());
    let p = cog_body_from_fk(model, &fk, &mut dp)?;
    Ok((p, dp))
}

/// [`cog_body_with_jacobian`] from an already computed forward kinematics
/// of a validated model ([`UamModel::validate`], not checked again here);
/// the derivative goes into `dp`, allocating only when its shape changes.
pub fn cog_body_from_fk(
    model: &UamModel,
    fk: &ArmFk,
    dp: &mut DMatrix<f64>,
) -> Result<Vector3<f64>, KinematicsError> {
    let n = fk.links.len();
    if model.link_mass_kg.len() != n {
        return Err(KinematicsError::DimensionMismatch {
            what: "link_mass_kg",
            expected: n,
            got: model.link_mass_kg.len(),
        });
    }
    if let crate::model::LinkCog::InLinkFrame(points) = &model.link_cog
        && points.len() != n
    {
        return Err(KinematicsError::DimensionMismatch {
            what: "link_cog",
            expected: n,
            got: points.len(),
        });
    }
    let total: f64 = model.link_mass_kg.iter().sum();
    let mut p = Vector3::zeros();
    crate::jacobian::ensure_shape(dp, 3, n);
    dp.fill(0.0);
    for (i, (frame, mass)) in fk.links.iter().zip(&model.link_mass_kg).enumerate() {
        let w = mass / total;
        let pg = frame.transform_point(&Vector3::from(model.cog_point_in_link_frame(i)));
        p += w * pg;
        // Joint j (1-based j ≤ i+1) turns link i about z_{j−1} through o_{j−1}.
        for j in 0..=i {
            let prev = if j == 0 { &fk.base } else { &fk.links[j - 1] };
            let z = prev.rotation.column(2).into_owned();
            let d = w * z.cross(&(pg - prev.origin));
            for r in 0..3 {
                dp[(r, j)] += d[r];
            }
        }
    }
    Ok(p)
}

/// The arm's CoG in the body frame, Eq. 13, metres.
pub fn cog_body_m(model: &UamModel, q: &[f64]) -> Result<[f64; 3], KinematicsError> {
    Ok(cog_body_with_jacobian(model, q)?.0.into())
}

/// CoG alignment task: `ᵇp_G`, `ʷp_Gxy`, `σ_G` and the analytic `J_G` (Eq. 13–16).
///
/// The body's roll and pitch enter through `R_b^w`; `J_G` differentiates w.r.t.
/// `ψ_b` and `q` (for `ψ_b` it is identically 0: yaw does not change a horizontal
/// distance, but it is computed, not assumed).
pub fn cog_task(model: &UamModel, body: &BodyPose, q: &[f64]) -> Result<CogTask, KinematicsError> {
    check_body(body)?;
    check_q(model, q)?;
    model.validate()?;
    let fk = arm_fk(model, q)?;
    let mut dp = DMatrix::zeros(3, q.len());
    let mut out = CogTask::default();
    cog_task_from_fk(model, body, &fk, &mut dp, &mut out)?;
    Ok(out)
}

impl Default for CogTask {
    /// Zero, with an empty `J_G` (sized by the first [`cog_task_from_fk`]).
    fn default() -> Self {
        Self {
            cog_body_m: [0.0; 3],
            cog_offset_world_xy_m: [0.0; 2],
            sigma_g: 0.0,
            j_g: DVector::zeros(0),
        }
    }
}

/// [`cog_task`] from an already computed forward kinematics of a validated
/// model, into `out`; `dp` is scratch space (3×n). No allocation once the
/// buffers have this arm's sizes.
pub fn cog_task_from_fk(
    model: &UamModel,
    body: &BodyPose,
    fk: &ArmFk,
    dp: &mut DMatrix<f64>,
    out: &mut CogTask,
) -> Result<(), KinematicsError> {
    check_body(body)?;
    let p = cog_body_from_fk(model, fk, dp)?;
    let n = fk.links.len();
    let r = rpy_to_matrix(body.rpy);
    let w = r * p;
    let sel = Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    let wxy = sel * w;
    let sigma_g = wxy.norm_squared();
    if out.j_g.len() != 4 + n {
        out.j_g = DVector::zeros(4 + n);
    }
    out.j_g.fill(0.0);
    let dw_dpsi = Vector3::z().cross(&w);
    out.j_g[3] = 2.0 * wxy.dot(&(sel * dw_dpsi));
    let sr = sel * r;
    for j in 0..n {
        let col = Vector3::new(dp[(0, j)], dp[(1, j)], dp[(2, j)]);
        out.j_g[4 + j] = 2.0 * wxy.dot(&(sr * col));
    }
    out.cog_body_m = p.into();
    out.cog_offset_world_xy_m = [wxy.x, wxy.y];
    out.sigma_g = sigma_g;
    Ok(())
}

/// Horizontal offset of the arm's CoG from the body's vertical axis, metres.
pub fn horizontal_cog_offset_m(
    model: &UamModel,
    body: &BodyPose,
    q: &[f64],
) -> Result<f64, KinematicsError> {
    Ok(cog_task(model, body, q)?.horizontal_offset_m())
}
