//! Kinematics of an unmanned aerial manipulator: DH forward kinematics, Jacobians, task functions.
//!
//! Conventions (world ENU, body FLU):
//! - `R_b^w = Rz(ψ) Ry(θ) Rx(φ)`, `Θ = (φ, θ, ψ)`; [`rotation`].
//! - The arm base sits at `mount_xyz_m` in the body with orientation
//!   `mount_rpy_rad` (default `Rx(π)`: base z points down); each link is
//!   standard DH `Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`; [`model`], [`fk`].
//! - `x_e = [P_e, Θ_e]`, `ẋ_e = T_e⁻¹ (J_q T_b ẋ_b + J_a q̇)`;
//!   `ξ_c = [Ṗ_b, ψ̇_b, q̇]` (4 + n), `ξ_uc = [φ̇_b, θ̇_b]`; [`jacobian`].
//! - Tasks: end-effector tracking, joint-limit avoidance, CoG alignment; [`tasks`].
//! - Hard joint limits as velocity bounds; [`limits`].
//! - All of it at one configuration; [`snapshot::evaluate`].
//! - Frame conversions to the autopilot's NED/FRD; [`frames`].
//!
//! The crate knows no configuration file: `uam-config` maps an airframe to
//! a [`UamModel`].

pub mod fk;
pub mod frames;
pub mod jacobian;
pub mod limits;
pub mod model;
pub mod rotation;
pub mod snapshot;
pub mod tasks;

pub use fk::{
    ArmFk, BodyPose, Frame, arm_ee_frame, arm_fk, arm_fk_into, ee_frame_world, ee_pose_world,
    frame_origins_world,
};
pub use jacobian::{EeJacobians, arm_jacobian_body, ee_jacobians, ee_jacobians_from_fk};
pub use limits::{JointRateBounds, joint_limit_rate_bounds};
pub use model::{DhLink, LinkCog, UamModel};
pub use rotation::EulerInverseSettings;
pub use snapshot::{EvalWorkspace, ModelSnapshot, evaluate, evaluate_into};
pub use tasks::{
    CogTask, cog_body_from_fk, cog_body_m, cog_task, cog_task_from_fk, ee_desired_rate,
    horizontal_cog_offset_m, j_l, j_l_into, scalar_task_desired_rate, sigma_l,
};

/// Errors of the kinematics library: bad input, never a panic.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// A vector or table has the wrong length.
    #[error("{what}: expected {expected} entries, got {got}")]
    DimensionMismatch {
        /// Which input.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// An input contains NaN or an infinity.
    #[error("{0} contains a non-finite value")]
    NonFinite(&'static str),
    /// Lower limit above upper limit for a joint (0-based index).
    #[error("joint {joint}: lower limit above upper limit")]
    InvalidLimits {
        /// 0-based joint index.
        joint: usize,
    },
    /// A scalar parameter is out of range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(&'static str),
    /// The model is inconsistent.
    #[error("invalid model: {0}")]
    InvalidModel(String),
}
