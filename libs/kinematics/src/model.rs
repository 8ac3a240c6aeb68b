//! The kinematic and mass model of the aerial manipulator.

use std::f64::consts::{FRAC_PI_2, PI};

use crate::KinematicsError;

/// One link of the arm in standard Denavit–Hartenberg form:
/// `T_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)` with `θ_i = q_i + theta_offset_rad`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhLink {
    /// Constant offset added to the joint position, radians.
    pub theta_offset_rad: f64,
    /// Offset along the previous z axis, metres.
    pub d_m: f64,
    /// Length along the new x axis, metres.
    pub a_m: f64,
    /// Twist about the new x axis, radians.
    pub alpha_rad: f64,
}

/// Where each link's centre of gravity lies.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkCog {
    /// Midpoint of the link's two frame origins (link `i`: origin of frame
    /// `i−1` to origin of frame `i`; link 1 starts at the arm base).
    Midpoint,
    /// One point per link, in metres, expressed in that link's own DH frame `i`
    /// (the frame at the link's distal end, which moves with the link).
    InLinkFrame(Vec<[f64; 3]>),
}

/// Kinematics and masses of the UAM: a body carrying an `n`-joint serial arm.
///
/// Body frame: FLU at the vehicle's centroid; world frame ENU. The arm base is
/// at `mount_xyz_m` in the body with orientation `Rz Ry Rx` of `mount_rpy_rad`.
/// The end-effector frame is the last DH frame shifted by `tool_xyz_m`
/// (expressed in that frame).
#[derive(Debug, Clone, PartialEq)]
pub struct UamModel {
    /// DH table, one entry per joint (base to tip).
    pub links: Vec<DhLink>,
    /// Arm base position in the body frame, metres.
    pub mount_xyz_m: [f64; 3],
    /// Arm base orientation in the body frame, ZYX roll–pitch–yaw, radians.
    pub mount_rpy_rad: [f64; 3],
    /// Tool point in the last DH frame, metres.
    pub tool_xyz_m: [f64; 3],
    /// Mass of each link, kg (same length as `links`).
    pub link_mass_kg: Vec<f64>,
    /// Centre of gravity of each link.
    pub link_cog: LinkCog,
}

impl UamModel {
    /// The paper's arm (Table I) with the stack's default mount, tool and masses.
    ///
    /// DH: `(d, a, α)` = (0.077, 0, 90°), (0, 0.130, 0), (0, 0.135, 0),
    /// (0, 0.126, 0); mount `(0, 0, −0.05)` m, `Rx(π)`; tool 0; masses
    /// `[0.05, 0.12, 0.10, 0.15]` kg; CoG at link midpoints.
    pub fn paper() -> Self {
        let link = |d_m: f64, a_m: f64, alpha_rad: f64| DhLink {
            theta_offset_rad: 0.0,
            d_m,
            a_m,
            alpha_rad,
        };
        Self {
            links: vec![
                link(0.077, 0.0, FRAC_PI_2),
                link(0.0, 0.130, 0.0),
                link(0.0, 0.135, 0.0),
                link(0.0, 0.126, 0.0),
            ],
            mount_xyz_m: [0.0, 0.0, -0.05],
            mount_rpy_rad: [PI, 0.0, 0.0],
            tool_xyz_m: [0.0, 0.0, 0.0],
            link_mass_kg: vec![0.05, 0.12, 0.10, 0.15],
            link_cog: LinkCog::Midpoint,
        }
    }

    /// Number of joints `n`.
    pub fn n_joints(&self) -> usize {
        self.links.len()
    }

    /// Number of controlled variables `4 + n` (`Ṗ_b`, `ψ̇_b`, `q̇`).
    pub fn n_controlled(&self) -> usize {
        4 + self.links.len()
    }

    /// Checks sizes and values: at least one joint, finite numbers, one mass per
    /// link, non-negative masses with a positive sum, one CoG point per link.
    pub fn validate(&self) -> Result<(), KinematicsError> {
        let n = self.links.len();
        if n == 0 {
            return Err(KinematicsError::InvalidModel("the arm has no links".into()));
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        for (i, l) in self.links.iter().enumerate() {
            if !finite(&[l.theta_offset_rad, l.d_m, l.a_m, l.alpha_rad]) {
                return Err(KinematicsError::InvalidModel(format!(
                    "DH link {} is not finite",
                    i + 1
                )));
            }
        }
        if !finite(&self.mount_xyz_m) || !finite(&self.mount_rpy_rad) || !finite(&self.tool_xyz_m) {
            return Err(KinematicsError::InvalidModel(
                "mount or tool offset is not finite".into(),
            ));
        }
        if self.link_mass_kg.len() != n {
            return Err(KinematicsError::DimensionMismatch {
                what: "link_mass_kg",
                expected: n,
                got: self.link_mass_kg.len(),
            });
        }
        if self.link_mass_kg.iter().any(|m| !m.is_finite() || *m < 0.0)
            || self.link_mass_kg.iter().sum::<f64>() <= 0.0
        {
            return Err(KinematicsError::InvalidModel(
                "link masses must be finite, non-negative, with a positive sum".into(),
            ));
        }
        if let LinkCog::InLinkFrame(points) = &self.link_cog {
            if points.len() != n {
                return Err(KinematicsError::DimensionMismatch {
                    what: "link_cog",
                    expected: n,
                    got: points.len(),
                });
            }
            if points.iter().any(|p| !finite(p)) {
                return Err(KinematicsError::InvalidModel(
                    "link CoG point is not finite".into(),
                ));
            }
        }
        Ok(())
    }

    /// Each link's CoG in its own DH frame `i`, resolving [`LinkCog::Midpoint`].
    ///
    /// The origin of frame `i−1` lies on joint `i`'s axis, so in frame `i` it
    /// is the constant point `Rx(−α)(−a, 0, −d)`; the midpoint is half of it.
    pub fn cog_points_in_link_frames(&self) -> Vec<[f64; 3]> {
        (0..self.links.len())
            .map(|i| self.cog_point_in_link_frame(i))
            .collect()
    }

    /// Link `i`'s CoG in its own DH frame (one entry of
    /// [`UamModel::cog_points_in_link_frames`], without building the list).
    /// Panics when `i` is not a link of a validated model.
    pub fn cog_point_in_link_frame(&self, i: usize) -> [f64; 3] {
        match &self.link_cog {
            LinkCog::InLinkFrame(points) => points[i],
            LinkCog::Midpoint => {
                let l = &self.links[i];
                let (s, c) = l.alpha_rad.sin_cos();
                // Rx(−α) applied to (−a, 0, −d).
                let prev = [-l.a_m, -s * l.d_m, -c * l.d_m];
                [0.5 * prev[0], 0.5 * prev[1], 0.5 * prev[2]]
            }
        }
    }
}

impl Default for UamModel {
    fn default() -> Self {
        Self::paper()
    }
}
