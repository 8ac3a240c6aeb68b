//! Everything the planner and the `uam model` command need at one configuration.

use nalgebra::{DMatrix, DVector};

use crate::KinematicsError;
use crate::fk::{ArmFk, BodyPose, arm_fk_into, check_body, check_q};
use crate::jacobian::{EeJacobians, ee_jacobians_from_fk};
use crate::model::UamModel;
use crate::rotation::EulerInverseSettings;
use crate::tasks::{CogTask, cog_task_from_fk, j_l_into, sigma_l};

/// The model evaluated at one body pose and joint state.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSnapshot {
    /// End-effector pose, Jacobians and the `T_e` singularity flag.
    pub ee: EeJacobians,
    /// `σ_L` (Eq. 9).
    pub sigma_l: f64,
    /// `J_L` (Eq. 10, `4 + n` entries).
    pub j_l: DVector<f64>,
    /// CoG task (Eq. 13–16): `ᵇp_G`, `σ_G`, `J_G`.
    pub cog: CogTask,
}

/// Evaluates FK, `J_c`/`J_uc`, `σ_L`/`J_L` and `σ_G`/`J_G` at once.
///
/// `q_min`/`q_max` are the joint limits of the joint-limit task (length n).
pub fn evaluate(
    model: &UamModel,
    body: &BodyPose,
    q: &[f64],
    q_min: &[f64],
    q_max: &[f64],
    settings: &EulerInverseSettings,
) -> Result<ModelSnapshot, KinematicsError> {
    check_body(body)?;
    check_q(model, q)?;
    model.validate()?;
    let mut ws = EvalWorkspace::default();
    let mut out = ModelSnapshot::default();
    evaluate_into(model, body, q, q_min, q_max, settings, &mut ws, &mut out)?;
    Ok(out)
}

impl Default for ModelSnapshot {
    /// Zero, with empty matrices (sized by the first [`evaluate_into`]).
    fn default() -> Self {
        Self {
            ee: EeJacobians::default(),
            sigma_l: 0.0,
            j_l: DVector::zeros(0),
            cog: CogTask::default(),
        }
    }
}

/// Scratch space of [`evaluate_into`]: the forward kinematics (computed once
/// for the EE and the CoG tasks) and the CoG derivative.
#[derive(Debug, Clone, Default)]
pub struct EvalWorkspace {
    fk: ArmFk,
    dp: DMatrix<f64>,
}

/// [`evaluate`] into `out`, reusing its matrices and `ws`: a control loop's
/// form, which does not allocate once the buffers have this arm's sizes.
/// The model must have passed [`UamModel::validate`] (done once, at
/// construction, not per call).
#[allow(clippy::too_many_arguments)]
pub fn evaluate_into(
    model: &UamModel,
    body: &BodyPose,
    q: &[f64],
    q_min: &[f64],
    q_max: &[f64],
    settings: &EulerInverseSettings,
    ws: &mut EvalWorkspace,
    out: &mut ModelSnapshot,
) -> Result<(), KinematicsError> {
    check_body(body)?;
    arm_fk_into(model, q, &mut ws.fk)?;
    ee_jacobians_from_fk(body, &ws.fk, settings, &mut out.ee)?;
    out.sigma_l = sigma_l(q, q_min, q_max)?;
    j_l_into(q, q_min, q_max, &mut out.j_l)?;
    cog_task_from_fk(model, body, &ws.fk, &mut ws.dp, &mut out.cog)?;
    Ok(())
}
