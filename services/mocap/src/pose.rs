//! One mocap sample to one `MocapPose`: the frame mapping, the tracked
//! flag and the stamp.

use uam_kinematics::frames::MocapWorld;
use uam_mocap_proto::BodySample;

/// A quaternion whose norm differs from 1 by more than this is degenerate
/// (a system sends unit quaternions; single precision keeps them within
/// 1e-6).
pub const QUAT_NORM_TOLERANCE: f64 = 0.01;

/// Largest system-reported latency taken as true, s; beyond it the report
/// is ignored (a clock step on the server) and only `mocap.latency_ms` is used.
pub const MAX_SYSTEM_LATENCY_S: f64 = 1.0;

/// A sample in the stack's world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Converted {
    /// Position, ENU, m (zero when the sample is degenerate).
    pub position_w_m: [f64; 3],
    /// ZYX roll, pitch, yaw of the body in ENU, rad (zero when degenerate).
    pub rpy_rad: [f64; 3],
    /// The system tracked the body and the pose is usable.
    pub tracked: bool,
    /// The pose was non-finite or its quaternion far from unit norm.
    pub degenerate: bool,
}

/// Maps `s` into ENU through `world`. An untracked sample keeps its
/// (finite) pose, as the system sent it, with `tracked = false`; a
/// degenerate one is published as zeros, untracked.
pub fn convert(s: &BodySample, world: &MocapWorld) -> Converted {
    let finite = s
        .position_m
        .iter()
        .chain(&s.quat_xyzw)
        .all(|v| v.is_finite());
    let norm = s.quat_xyzw.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !finite || (norm - 1.0).abs() > QUAT_NORM_TOLERANCE {
        return Converted {
            position_w_m: [0.0; 3],
            rpy_rad: [0.0; 3],
            tracked: false,
            degenerate: true,
        };
    }
    let q = s.quat_xyzw.map(|v| v / norm);
    Converted {
        position_w_m: world.position_to_enu(s.position_m),
        rpy_rad: world.rpy_of_quat_xyzw(q),
        tracked: s.tracked,
        degenerate: false,
    }
}

/// The sample's latency from capture to receipt, ns: the system's own
/// report (when it gives a plausible one) plus the configured latency.
pub fn latency_ns(s: &BodySample, configured_ns: u64) -> u64 {
    let system = s
        .system_latency_s
        .filter(|l| l.is_finite() && (0.0..=MAX_SYSTEM_LATENCY_S).contains(l))
        .map_or(0, |l| (l * 1e9).round() as u64);
    system + configured_ns
}

/// The trace id of a sample: the system's frame number where the protocol
/// gives one (NatNet), else `count`, the service's count of samples.
pub fn trace_id(s: &BodySample, count: u64) -> u64 {
    s.frame.unwrap_or(count)
}

/// Stamps one topic's samples: receipt time minus the latency, never in
/// the future and strictly after the previous stamp (subscribers drop a
/// stamp that does not advance).
#[derive(Debug, Clone, Default)]
pub struct Stamper {
    last: Option<u64>,
}

impl Stamper {
    /// The stamp of a sample received at `now_ns` (stack clock) that was
    /// captured `latency_ns` earlier; `None` when no stamp after the
    /// previous one is possible without one in the future (drop it).
    pub fn stamp(&mut self, now_ns: u64, latency_ns: u64) -> Option<u64> {
        let mut t = now_ns.saturating_sub(latency_ns);
        if let Some(last) = self.last {
            if last >= now_ns {
                return None;
            }
            t = t.max(last + 1);
        }
        self.last = Some(t);
        Some(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uam_kinematics::frames::UpAxis;

    fn sample(p: [f64; 3], q: [f64; 4], tracked: bool) -> BodySample {
        BodySample {
            body: 0,
            position_m: p,
            quat_xyzw: q,
            tracked,
            mean_error_m: None,
            system_latency_s: None,
            frame: None,
        }
    }

    const Y_UP: MocapWorld = MocapWorld {
        up: UpAxis::Y,
        offset_m: [0.0; 3],
        yaw_rad: 0.0,
    };

    #[test]
    fn a_y_up_sample_becomes_an_enu_pose() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let c = convert(&sample([1.0, 2.0, 3.0], [0.0, h, 0.0, h], true), &Y_UP);
        assert_eq!(c.position_w_m, [1.0, -3.0, 2.0]);
        assert!(c.rpy_rad[0].abs() < 1e-12 && c.rpy_rad[1].abs() < 1e-12);
        assert!((c.rpy_rad[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(c.tracked && !c.degenerate);
        // Untracked keeps the pose but says so.
        let c = convert(&sample([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0], false), &Y_UP);
        assert_eq!((c.tracked, c.degenerate), (false, false));
        assert_eq!(c.position_w_m, [1.0, -3.0, 2.0]);
    }

    #[test]
    fn non_finite_or_non_unit_poses_are_degenerate_and_untracked() {
        for s in [
            sample([f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], true),
            sample([0.0, 0.0, 0.0], [0.0, 0.0, f64::INFINITY, 1.0], true),
            sample([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], true),
            sample([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.05], true),
        ] {
            let c = convert(&s, &MocapWorld::default());
            assert!(c.degenerate && !c.tracked, "{s:?}");
            assert_eq!((c.position_w_m, c.rpy_rad), ([0.0; 3], [0.0; 3]));
        }
        // A slightly off norm (single precision) is fine and normalised.
        let c = convert(
            &sample([0.0; 3], [0.0, 0.0, 0.0, 1.000_001], true),
            &MocapWorld::default(),
        );
        assert!(c.tracked && !c.degenerate);
    }

    #[test]
    fn latency_is_the_system_report_plus_the_configured_one() {
        let mut s = sample([0.0; 3], [0.0, 0.0, 0.0, 1.0], true);
        assert_eq!(latency_ns(&s, 2_000_000), 2_000_000);
        s.system_latency_s = Some(0.005);
        assert_eq!(latency_ns(&s, 2_000_000), 7_000_000);
        for bad in [-0.001, 5.0, f64::NAN] {
            s.system_latency_s = Some(bad);
            assert_eq!(latency_ns(&s, 2_000_000), 2_000_000, "{bad}");
        }
    }

    #[test]
    fn stamps_are_receipt_minus_latency_never_ahead_and_always_advancing() {
        let mut st = Stamper::default();
        assert_eq!(st.stamp(1_000_000, 300_000), Some(700_000));
        // A later sample with more latency would go back: it is put just after.
        assert_eq!(st.stamp(1_100_000, 600_000), Some(700_001));
        assert_eq!(st.stamp(2_000_000, 0), Some(2_000_000));
        // The clock did not move (a stalled sim clock): no stamp is possible.
        assert_eq!(st.stamp(2_000_000, 0), None);
        // A latency larger than the clock saturates at 0 on the first sample.
        assert_eq!(Stamper::default().stamp(5, 10), Some(0));
    }
}
