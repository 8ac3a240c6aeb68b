//! Everything the planner and the `uam model` command need at one configuration.

use nalgebra::DVector;

use crate::KinematicsError;
use crate::fk::BodyPose;
use crate::jacobian::{EeJacobians, ee_jacobians};
use crate::model::UamModel;
use crate::rotation::EulerInverseSettings;
use crate::tasks::{CogTask, cog_task, j_l, sigma_l};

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
    let ee = ee_jacobians(model, body, q, settings)?;
    Ok(ModelSnapshot {
        ee,
        sigma_l: sigma_l(q, q_min, q_max)?,
        j_l: j_l(q, q_min, q_max)?,
        cog: cog_task(model, body, q)?,
    })
}
