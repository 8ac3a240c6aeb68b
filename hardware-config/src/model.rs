//! The model of an airframe file in `uam-kinematics`' types: DH rows,
//! mount, tool, masses and CoGs. The estimator, the planner, the simulator
//! and the tools build their model here, so that all of them use one.

use uam_kinematics::{DhLink, LinkCog, UamModel};

use crate::Airframe;

/// A value built from an airframe file.
pub trait FromAirframe {
    /// The value the settings of `a` describe.
    fn from_airframe(a: &Airframe) -> Self;
}

impl FromAirframe for UamModel {
    /// The kinematic and mass model of `a`: one DH row and mass per joint,
    /// the arm mount and tool offset. When every joint gives an explicit
    /// `cog_m`, the CoGs are [`LinkCog::InLinkFrame`]; when none does, they
    /// are [`LinkCog::Midpoint`]. A mix resolves the missing ones to their
    /// link's midpoint, so that a partly filled table still means what it says.
    fn from_airframe(a: &Airframe) -> Self {
        let links: Vec<DhLink> = a
            .arm
            .joints
            .iter()
            .map(|j| DhLink {
                theta_offset_rad: j.theta_offset_rad,
                d_m: j.d_m,
                a_m: j.a_m,
                alpha_rad: j.alpha_rad,
            })
            .collect();
        let mut model = UamModel {
            links,
            mount_xyz_m: a.arm.mount_xyz_m,
            mount_rpy_rad: a.arm.mount_rpy_rad,
            tool_xyz_m: a.arm.tool_xyz_m,
            link_mass_kg: a.arm.joints.iter().map(|j| j.mass_kg).collect(),
            link_cog: LinkCog::Midpoint,
        };
        if a.arm.joints.iter().any(|j| j.cog_m.is_some()) {
            let midpoints = model.cog_points_in_link_frames();
            let points = a
                .arm
                .joints
                .iter()
                .zip(midpoints)
                .map(|(j, mid)| j.cog_m.unwrap_or(mid))
                .collect();
            model.link_cog = LinkCog::InLinkFrame(points);
        }
        model
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_airframe_is_the_paper_model() {
        let m = UamModel::from_airframe(&Airframe::paper());
        assert_eq!(m, UamModel::paper());
        assert!(m.validate().is_ok());
    }

    #[test]
    fn explicit_cogs_and_offsets_are_carried() {
        let a = Airframe::paper_with(&[
            "arm.joints[1].cog_m=[-0.05, 0.0, 0.01]".into(),
            "arm.tool_xyz_m=[0.02, 0.0, 0.0]".into(),
            "arm.joints[3].mass_kg=0.2".into(),
        ])
        .unwrap();
        let m = UamModel::from_airframe(&a);
        assert_eq!(m.tool_xyz_m, [0.02, 0.0, 0.0]);
        assert_eq!(m.link_mass_kg[3], 0.2);
        let mid = UamModel::paper().cog_points_in_link_frames();
        match &m.link_cog {
            LinkCog::InLinkFrame(p) => {
                assert_eq!(p[1], [-0.05, 0.0, 0.01]);
                assert_eq!(p[0], mid[0]);
                assert_eq!(p[2], mid[2]);
                assert_eq!(p[3], mid[3]);
            }
            LinkCog::Midpoint => panic!("explicit CoG lost"),
        }
        // The explicit CoG moves the arm's centre of gravity.
        let q = [0.0, 0.3, 0.2, 0.1];
        let c0 = uam_kinematics::cog_body_m(&UamModel::paper(), &q).unwrap();
        let c1 = uam_kinematics::cog_body_m(&m, &q).unwrap();
        assert!((c0[0] - c1[0]).abs() > 1e-3);
    }
}
