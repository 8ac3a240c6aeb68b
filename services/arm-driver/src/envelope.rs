//! The arm driver's own envelope: joint rates, joint positions and the
//! reference's staleness narrowed to [`uam_msgs::envelope`], which no
//! airframe value widens.
//!
//! [`crate::spec::core_config`] narrows the airframe's bounds (before the
//! driver pulls the limits in by half a goal step), and
//! [`crate::ArmDriverCore::new`] narrows again whatever configuration it is
//! given (a `CoreConfig` built in code), so every rate it integrates and
//! every goal it writes stays within `min(airframe bound, envelope)`.

use uam_msgs::envelope;

use crate::CoreConfig;

/// `cfg` with every joint's rate bounds narrowed to
/// [`envelope::JOINT_VELOCITY_RADPS`], its position limits to
/// [`envelope::JOINT_POSITION_RAD`], and the reference's staleness capped
/// at [`envelope::REFERENCE_TIMEOUT_MS`]. Each bound is clamped into the
/// envelope, so ordered bounds stay ordered (a range wholly outside the
/// envelope collapses onto its edge: the joint is locked there).
pub fn within_envelope(mut cfg: CoreConfig) -> CoreConfig {
    let q = envelope::JOINT_POSITION_RAD;
    let v = envelope::JOINT_VELOCITY_RADPS;
    for b in [&mut cfg.q_min_rad, &mut cfg.q_max_rad] {
        b.iter_mut().for_each(|x| *x = q.clamp(*x));
    }
    for b in [&mut cfg.qdot_min_radps, &mut cfg.qdot_max_radps] {
        b.iter_mut().for_each(|x| *x = v.clamp(*x));
    }
    let stale_max_ns = (envelope::REFERENCE_TIMEOUT_MS.max * 1e6) as u64;
    cfg.stale_timeout_ns = cfg.stale_timeout_ns.min(stale_max_ns);
    cfg
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ArmDriverCore, RefStatus, core_config};

    const MS: u64 = 1_000_000;

    /// The paper airframe widened in code (never validated): 30 rad/s and
    /// ±10 rad on every moving joint, a 10 s reference timeout.
    fn over_wide() -> uam_config::Airframe {
        let mut a = uam_config::Airframe::paper();
        for j in &mut a.arm.joints[1..] {
            j.velocity_radps = [-30.0, 30.0];
            j.limit_rad = [-10.0, 10.0];
        }
        a.timeouts.reference_ms = 10_000.0;
        a
    }

    /// The core's configuration of `a` as it is, not narrowed.
    fn raw(a: &uam_config::Airframe) -> CoreConfig {
        let j = &a.arm.joints;
        let mut c = CoreConfig::new(
            j.iter().map(|j| j.limit_rad[0]).collect(),
            j.iter().map(|j| j.limit_rad[1]).collect(),
            j.iter().map(|j| j.velocity_radps[0]).collect(),
            j.iter().map(|j| j.velocity_radps[1]).collect(),
        );
        c.stale_timeout_ns = (a.timeouts.reference_ms * 1e6) as u64;
        c
    }

    #[test]
    fn an_over_wide_airframe_gets_joint_rates_and_goals_within_the_envelope() {
        let pi = std::f64::consts::PI;
        let vmax = envelope::JOINT_VELOCITY_RADPS.max;
        // The airframe's own configuration is narrowed ...
        let cfg = core_config(&over_wide()).unwrap();
        assert_eq!(
            (cfg.qdot_min_radps[1], cfg.qdot_max_radps[1]),
            (-vmax, vmax)
        );
        assert_eq!((cfg.q_min_rad[2], cfg.q_max_rad[2]), (-pi, pi));
        assert_eq!(cfg.stale_timeout_ns, 250 * MS);
        // ... and so is one built in code, by the core itself.
        let cfg = raw(&over_wide());
        assert_eq!(cfg.qdot_max_radps[1], 30.0);
        let mut c = ArmDriverCore::new(cfg, &[0.0; 4]).unwrap();
        c.on_reference(0, &[5.0, 30.0, -30.0, 1.0]).unwrap();
        // The locked joint stays locked; the others get at most the envelope.
        assert_eq!(c.reference(), &[0.0, vmax, -vmax, 1.0]);
        assert_eq!(c.counters().rate_clamped, 1);
        // 0.2 s of integration moves a goal by at most 2 rad/s × 0.2 s.
        for k in 1..=20 {
            assert_eq!(c.step(k * 10 * MS, 0.01), RefStatus::Fresh);
        }
        let g = c.goals();
        assert!((g[1] - vmax * 0.2).abs() < 1e-9, "{g:?}");
        assert!((g[2] + vmax * 0.2).abs() < 1e-9, "{g:?}");
        // The reference goes stale at the envelope's 250 ms, not at 10 s.
        assert_eq!(c.status(249 * MS), RefStatus::Fresh);
        assert_eq!(c.status(251 * MS), RefStatus::Stale);
        // Goals never pass ±π, whatever the airframe's limits.
        c.on_reference(300 * MS, &[0.0, 30.0, -30.0, 0.0]).unwrap();
        for k in 0..400 {
            c.step(300 * MS + k * 5 * MS / 10, 0.05);
        }
        assert_eq!(&c.goals()[1..3], &[pi, -pi]);
        assert!(c.counters().position_clamped > 0);
        // A start beyond ±π is brought inside too.
        let c = ArmDriverCore::new(raw(&over_wide()), &[0.0, 7.0, -7.0, 0.0]);
        assert_eq!(&c.unwrap().goals()[1..3], &[pi, -pi]);
    }

    #[test]
    fn narrower_bounds_are_kept_and_outside_ranges_lock_on_the_edge() {
        let shipped = core_config(&uam_config::Airframe::paper()).unwrap();
        assert_eq!(within_envelope(shipped.clone()), shipped);
        let mut odd = shipped;
        odd.q_min_rad[1] = 4.0;
        odd.q_max_rad[1] = 5.0;
        let n = within_envelope(odd);
        let pi = std::f64::consts::PI;
        assert_eq!((n.q_min_rad[1], n.q_max_rad[1]), (pi, pi));
    }
}
