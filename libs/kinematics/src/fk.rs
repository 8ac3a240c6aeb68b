//! Forward kinematics: the arm by DH with the mount, and the end-effector in the world.

use nalgebra::{Matrix3, Vector3};

use crate::KinematicsError;
use crate::model::UamModel;
use crate::rotation::{matrix_to_rpy, rot_x, rot_z, rpy_to_matrix};

/// A rigid frame: origin and orientation (columns are the frame's axes) in a parent frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Origin in the parent frame, metres.
    pub origin: Vector3<f64>,
    /// Orientation: maps vectors of this frame into the parent frame.
    pub rotation: Matrix3<f64>,
}

impl Frame {
    /// The parent frame itself.
    pub fn identity() -> Self {
        Self {
            origin: Vector3::zeros(),
            rotation: Matrix3::identity(),
        }
    }

    /// `self ∘ child`: the child frame (given in `self`) expressed in `self`'s parent.
    pub fn compose(&self, child: &Frame) -> Frame {
        Frame {
            origin: self.origin + self.rotation * child.origin,
            rotation: self.rotation * child.rotation,
        }
    }

    /// A point given in this frame, expressed in the parent.
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.origin + self.rotation * p
    }

    /// `[x, y, z, roll, pitch, yaw]` of this frame in its parent (ZYX Euler).
    pub fn pose6(&self) -> [f64; 6] {
        let rpy = matrix_to_rpy(&self.rotation);
        [
            self.origin.x,
            self.origin.y,
            self.origin.z,
            rpy[0],
            rpy[1],
            rpy[2],
        ]
    }
}

/// Pose of the body in the world: position (ENU, metres) and ZYX RPY (radians).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyPose {
    /// `P_b`, metres.
    pub position: [f64; 3],
    /// `Θ_b = (φ, θ, ψ)`, radians.
    pub rpy: [f64; 3],
}

impl BodyPose {
    /// A level body (roll = pitch = 0) at `position` with yaw `yaw`.
    pub fn level(position: [f64; 3], yaw: f64) -> Self {
        Self {
            position,
            rpy: [0.0, 0.0, yaw],
        }
    }

    /// The body frame in the world.
    pub fn frame(&self) -> Frame {
        Frame {
            origin: Vector3::from(self.position),
            rotation: rpy_to_matrix(self.rpy),
        }
    }
}

/// The arm's frames in the body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmFk {
    /// Arm base (DH frame 0).
    pub base: Frame,
    /// DH frames 1..=n.
    pub links: Vec<Frame>,
    /// End-effector frame: frame n shifted by the tool offset.
    pub ee: Frame,
}

impl Default for ArmFk {
    /// No links, every frame the identity.
    fn default() -> Self {
        Self {
            base: Frame::identity(),
            links: Vec::new(),
            ee: Frame::identity(),
        }
    }
}

impl ArmFk {
    /// DH frame `k` for `k = 0..=n` (0 is the base).
    pub fn frame(&self, k: usize) -> Option<&Frame> {
        if k == 0 {
            Some(&self.base)
        } else {
            self.links.get(k - 1)
        }
    }
}

/// The DH transform `Rz(θ) Tz(d) Tx(a) Rx(α)` of one link.
pub fn dh_transform(theta: f64, d: f64, a: f64, alpha: f64) -> Frame {
    let rz = rot_z(theta);
    Frame {
        origin: Vector3::new(0.0, 0.0, d) + rz * Vector3::new(a, 0.0, 0.0),
        rotation: rz * rot_x(alpha),
    }
}

pub(crate) fn check_q(model: &UamModel, q: &[f64]) -> Result<(), KinematicsError> {
    if q.len() != model.n_joints() {
        return Err(KinematicsError::DimensionMismatch {
            what: "q",
            expected: model.n_joints(),
            got: q.len(),
        });
    }
    if q.iter().any(|v| !v.is_finite()) {
        return Err(KinematicsError::NonFinite("q"));
    }
    Ok(())
}

pub(crate) fn check_body(body: &BodyPose) -> Result<(), KinematicsError> {
    if body
        .position
        .iter()
        .chain(&body.rpy)
        .any(|v| !v.is_finite())
    {
        return Err(KinematicsError::NonFinite("body pose"));
    }
    Ok(())
}

/// Forward kinematics of the arm in the body frame at joint positions `q`.
pub fn arm_fk(model: &UamModel, q: &[f64]) -> Result<ArmFk, KinematicsError> {
    let mut out = ArmFk {
        links: Vec::with_capacity(q.len()),
        ..ArmFk::default()
    };
    arm_fk_into(model, q, &mut out)?;
    Ok(out)
}

/// [`arm_fk`] into `out`, reusing its buffer: no allocation once `out` has
/// held this many links.
pub fn arm_fk_into(model: &UamModel, q: &[f64], out: &mut ArmFk) -> Result<(), KinematicsError> {
    check_q(model, q)?;
    out.links.clear();
    let (base, ee) = chain(model, q, |f| out.links.push(f));
    out.base = base;
    out.ee = ee;
    Ok(())
}

/// The end-effector frame in the body frame: [`ArmFk::ee`] without the
/// other frames, and without allocating.
pub fn arm_ee_frame(model: &UamModel, q: &[f64]) -> Result<Frame, KinematicsError> {
    check_q(model, q)?;
    Ok(chain(model, q, |_| {}).1)
}

/// The DH chain at `q` (checked): the base and the end-effector frames,
/// each link frame 1..=n handed to `each` in order.
fn chain(model: &UamModel, q: &[f64], mut each: impl FnMut(Frame)) -> (Frame, Frame) {
    let base = Frame {
        origin: Vector3::from(model.mount_xyz_m),
        rotation: rpy_to_matrix(model.mount_rpy_rad),
    };
    let mut current = base;
    for (link, qi) in model.links.iter().zip(q) {
        let t = dh_transform(
            qi + link.theta_offset_rad,
            link.d_m,
            link.a_m,
            link.alpha_rad,
        );
        current = current.compose(&t);
        each(current);
    }
    let ee = current.compose(&Frame {
        origin: Vector3::from(model.tool_xyz_m),
        rotation: Matrix3::identity(),
    });
    (base, ee)
}

/// End-effector frame in the world from the body pose and `q` (Eq. 1).
pub fn ee_frame_world(
    model: &UamModel,
    body: &BodyPose,
    q: &[f64],
) -> Result<Frame, KinematicsError> {
    check_body(body)?;
    Ok(body.frame().compose(&arm_ee_frame(model, q)?))
}

/// End-effector pose `x_e = [P_e, Θ_e]` in the world (ZYX Euler).
pub fn ee_pose_world(
    model: &UamModel,
    body: &BodyPose,
    q: &[f64],
) -> Result<[f64; 6], KinematicsError> {
    Ok(ee_frame_world(model, body, q)?.pose6())
}

/// World positions of the body origin, the arm base, DH frames 1..=n and the
/// end-effector, in that order (`n + 3` points), for plotting.
pub fn frame_origins_world(
    model: &UamModel,
    body: &BodyPose,
    q: &[f64],
) -> Result<Vec<[f64; 3]>, KinematicsError> {
    check_body(body)?;
    let arm = arm_fk(model, q)?;
    let b = body.frame();
    let mut out = Vec::with_capacity(q.len() + 3);
    out.push(body.position);
    out.push(b.transform_point(&arm.base.origin).into());
    for f in &arm.links {
        out.push(b.transform_point(&f.origin).into());
    }
    out.push(b.transform_point(&arm.ee.origin).into());
    Ok(out)
}
