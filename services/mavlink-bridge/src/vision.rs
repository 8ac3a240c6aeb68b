//! The mocap body pose forwarded to the autopilot as external vision.
//!
//! Indoors PX4 has no GPS: its EKF2 holds position only on the external
//! vision (EV) the companion sends. [`VisionForwarder`] decides, per
//! `mocap/body` sample, whether it goes out as ODOMETRY
//! ([`uam_mavlink_link::vision_odometry`]: `MAV_FRAME_LOCAL_FRD`,
//! `MAV_ESTIMATOR_TYPE_VISION`, velocity and covariances unknown) and with
//! which reset counter.
//!
//! A sample is never sent when it is untracked, non-finite, stamped more
//! than [`uam_msgs::stamp::FUTURE_MARGIN_NS`] in the future, older than the
//! staleness time (`timeouts.mocap_ms`), or not newer than the last one
//! sent. The rest go out at the mocap rate, capped at `mavlink.odometry_rate_hz`
//! on a grid of sample times (so 120 Hz mocap capped at 50 Hz gives 50 Hz, not
//! every third sample).
//!
//! Reset counter: the track restarts when a usable sample follows a gap
//! (untracked, stale or missing samples) longer than the restart time
//! (`timeouts.mocap_ms` too) since the last usable one; the counter then
//! goes up by one (wrapping at 255), so that EKF2 resets its position to
//! the new pose instead of rejecting the jump as an outlier. The first
//! sample ever starts at 0. Quality is 100 for every sample sent (an
//! untracked one is never sent).

use uam_kinematics::frames::rpy_to_quat;
use uam_mavlink_link::VisionPose;
use uam_msgs::stamp::FUTURE_MARGIN_NS;

/// One `mocap/body` sample as the forwarder sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodySample {
    /// Sample (capture) time, ns, stack clock.
    pub stamp_ns: u64,
    /// Position in the world, ENU, m.
    pub position_enu_m: [f64; 3],
    /// ZYX roll, pitch, yaw of the body (FLU) in the world (ENU), rad.
    pub rpy_rad: [f64; 3],
    /// Whether the tracker saw the body.
    pub tracked: bool,
}

/// Settings of [`VisionForwarder`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VisionConfig {
    /// Shortest time between two sent poses, by sample time, ns (20 ms: 50 Hz).
    pub min_period_ns: u64,
    /// A sample older than this at `now` is stale and not sent, ns (100 ms).
    pub stale_after_ns: u64,
    /// A gap between usable samples longer than this restarts the track
    /// (reset counter + 1), ns (100 ms).
    pub restart_after_ns: u64,
}

impl Default for VisionConfig {
    fn default() -> Self {
        Self {
            min_period_ns: 20_000_000,
            stale_after_ns: 100_000_000,
            restart_after_ns: 100_000_000,
        }
    }
}

/// Why a sample was not sent, or that it was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VisionVerdict {
    /// Sent (with this reset counter).
    Sent {
        /// The reset counter it carries.
        reset_counter: u8,
    },
    /// The tracker did not see the body.
    Untracked,
    /// A value is NaN or infinite.
    NonFinite,
    /// Stamped more than [`FUTURE_MARGIN_NS`] ahead of the clock.
    Future,
    /// Older than the staleness time.
    Stale,
    /// Not newer than the last pose sent.
    OutOfOrder,
    /// Within the rate cap of the last pose sent.
    RateLimited,
}

/// Counters of [`VisionForwarder`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct VisionStats {
    /// Poses sent.
    pub sent: u64,
    /// Untracked samples.
    pub untracked: u64,
    /// Non-finite samples.
    pub non_finite: u64,
    /// Future-stamped samples.
    pub future: u64,
    /// Stale samples.
    pub stale: u64,
    /// Samples not newer than the last one sent.
    pub out_of_order: u64,
    /// Samples skipped by the rate cap.
    pub rate_limited: u64,
    /// Track restarts (reset counter increments).
    pub restarts: u64,
}

/// Decides which mocap samples go to the autopilot as external vision.
#[derive(Debug, Clone)]
pub struct VisionForwarder {
    config: VisionConfig,
    /// Sample time of the last usable sample (sent or rate-limited).
    last_usable_ns: Option<u64>,
    /// Sample time of the last pose sent.
    last_sent_ns: Option<u64>,
    /// Next slot of the rate grid, by sample time.
    next_due_ns: u64,
    reset_counter: u8,
    stats: VisionStats,
}

impl VisionForwarder {
    /// A forwarder that has sent nothing yet (reset counter 0).
    pub fn new(config: VisionConfig) -> Self {
        Self {
            config,
            last_usable_ns: None,
            last_sent_ns: None,
            next_due_ns: 0,
            reset_counter: 0,
            stats: VisionStats::default(),
        }
    }

    /// Counters.
    pub fn stats(&self) -> VisionStats {
        self.stats
    }

    /// The reset counter of the current track.
    pub fn reset_counter(&self) -> u8 {
        self.reset_counter
    }

    /// Whether a pose was sent within the staleness time before `now_ns`
    /// (by sample time): the autopilot has fresh external vision.
    pub fn streaming(&self, now_ns: u64) -> bool {
        self.last_sent_ns
            .is_some_and(|t| now_ns.saturating_sub(t) <= self.config.stale_after_ns)
    }

    /// A sample at `now_ns`: the pose to send, if any, and why.
    pub fn on_sample(
        &mut self,
        now_ns: u64,
        s: &BodySample,
    ) -> (Option<VisionPose>, VisionVerdict) {
        let v = self.judge(now_ns, s);
        let s_ = &mut self.stats;
        match v {
            VisionVerdict::Sent { .. } => s_.sent += 1,
            VisionVerdict::Untracked => s_.untracked += 1,
            VisionVerdict::NonFinite => s_.non_finite += 1,
            VisionVerdict::Future => s_.future += 1,
            VisionVerdict::Stale => s_.stale += 1,
            VisionVerdict::OutOfOrder => s_.out_of_order += 1,
            VisionVerdict::RateLimited => s_.rate_limited += 1,
        }
        let pose = matches!(v, VisionVerdict::Sent { .. }).then(|| VisionPose {
            time_usec: s.stamp_ns / 1_000,
            position_enu_m: s.position_enu_m,
            quat_wxyz: rpy_to_quat(s.rpy_rad),
            reset_counter: self.reset_counter,
            quality: 100,
        });
        (pose, v)
    }

    fn judge(&mut self, now_ns: u64, s: &BodySample) -> VisionVerdict {
        if !s.tracked {
            return VisionVerdict::Untracked;
        }
        if !s
            .position_enu_m
            .iter()
            .chain(&s.rpy_rad)
            .all(|x| x.is_finite())
        {
            return VisionVerdict::NonFinite;
        }
        if s.stamp_ns > now_ns.saturating_add(FUTURE_MARGIN_NS) {
            return VisionVerdict::Future;
        }
        if now_ns.saturating_sub(s.stamp_ns) > self.config.stale_after_ns {
            return VisionVerdict::Stale;
        }
        if self.last_usable_ns.is_some_and(|t| s.stamp_ns <= t) {
            return VisionVerdict::OutOfOrder;
        }
        let restart = self
            .last_usable_ns
            .is_some_and(|t| s.stamp_ns - t > self.config.restart_after_ns);
        self.last_usable_ns = Some(s.stamp_ns);
        if restart {
            self.reset_counter = self.reset_counter.wrapping_add(1);
            self.stats.restarts += 1;
        } else if self.last_sent_ns.is_some() && s.stamp_ns < self.next_due_ns {
            return VisionVerdict::RateLimited;
        }
        let period = self.config.min_period_ns;
        // On the grid while keeping up; a sample past the next slot (a gap,
        // a restart) starts a new grid at itself.
        self.next_due_ns = if self.last_sent_ns.is_some()
            && !restart
            && s.stamp_ns < self.next_due_ns.saturating_add(period)
        {
            self.next_due_ns.saturating_add(period)
        } else {
            s.stamp_ns.saturating_add(period)
        };
        self.last_sent_ns = Some(s.stamp_ns);
        VisionVerdict::Sent {
            reset_counter: self.reset_counter,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn sample(stamp_ns: u64) -> BodySample {
        BodySample {
            stamp_ns,
            position_enu_m: [1.0, 2.0, 3.0],
            rpy_rad: [0.0, 0.0, 0.3],
            tracked: true,
        }
    }

    fn fwd() -> VisionForwarder {
        VisionForwarder::new(VisionConfig::default())
    }

    #[test]
    fn a_tracked_fresh_sample_is_sent_with_its_time_and_quality() {
        let mut f = fwd();
        let (pose, v) = f.on_sample(1_000 * MS + 2 * MS, &sample(1_000 * MS));
        assert_eq!(v, VisionVerdict::Sent { reset_counter: 0 });
        let p = pose.expect("sent");
        assert_eq!(p.time_usec, 1_000_000);
        assert_eq!(p.quality, 100);
        assert_eq!(p.position_enu_m, [1.0, 2.0, 3.0]);
        assert!(f.streaming(1_050 * MS));
        assert!(!f.streaming(1_101 * MS));
    }

    #[test]
    fn unusable_samples_are_never_sent() {
        let mut f = fwd();
        let now = 1_000 * MS;
        let untracked = BodySample {
            tracked: false,
            ..sample(now)
        };
        assert_eq!(
            f.on_sample(now, &untracked),
            (None, VisionVerdict::Untracked)
        );
        let mut nan = sample(now);
        nan.rpy_rad[2] = f64::NAN;
        assert_eq!(f.on_sample(now, &nan), (None, VisionVerdict::NonFinite));
        let mut inf = sample(now);
        inf.position_enu_m[0] = f64::INFINITY;
        assert_eq!(f.on_sample(now, &inf).1, VisionVerdict::NonFinite);
        let future = sample(now + FUTURE_MARGIN_NS + 1);
        assert_eq!(f.on_sample(now, &future), (None, VisionVerdict::Future));
        let stale = sample(now - 101 * MS);
        assert_eq!(f.on_sample(now, &stale), (None, VisionVerdict::Stale));
        assert_eq!(f.stats().sent, 0);
        assert!(!f.streaming(now));
        // Just inside both margins: sent.
        assert!(f.on_sample(now, &sample(now - 100 * MS)).0.is_some());
        assert!(
            f.on_sample(now, &sample(now + FUTURE_MARGIN_NS))
                .0
                .is_some()
        );
        let s = f.stats();
        assert_eq!(
            (s.untracked, s.non_finite, s.future, s.stale, s.sent),
            (1, 2, 1, 1, 2)
        );
    }

    #[test]
    fn a_repeated_or_older_sample_is_not_sent_again() {
        let mut f = fwd();
        assert!(f.on_sample(100 * MS, &sample(100 * MS)).0.is_some());
        assert_eq!(
            f.on_sample(130 * MS, &sample(100 * MS)).1,
            VisionVerdict::OutOfOrder
        );
        assert_eq!(
            f.on_sample(130 * MS, &sample(90 * MS)).1,
            VisionVerdict::OutOfOrder
        );
    }

    #[test]
    fn mocap_at_120_hz_goes_out_at_the_50_hz_cap() {
        let mut f = fwd();
        let period = 1_000_000_000 / 120;
        let start = 1_000 * MS;
        let n = 1200; // 10 s
        let mut sent = 0;
        for i in 0..n {
            let t = start + i * period;
            if f.on_sample(t, &sample(t)).0.is_some() {
                sent += 1;
            }
        }
        assert!((499..=501).contains(&sent), "{sent} sent in 10 s");
        assert_eq!(f.stats().restarts, 0);
    }

    #[test]
    fn mocap_slower_than_the_cap_is_sent_whole() {
        let mut f = fwd();
        for i in 0..100u64 {
            let t = 1_000 * MS + i * 33 * MS; // 30 Hz
            assert!(f.on_sample(t, &sample(t)).0.is_some(), "sample {i}");
        }
    }

    #[test]
    fn the_reset_counter_goes_up_when_the_track_restarts() {
        let mut f = fwd();
        let period = 10 * MS;
        let mut t = 1_000 * MS;
        for _ in 0..10 {
            f.on_sample(t, &sample(t));
            t += period;
        }
        assert_eq!(f.reset_counter(), 0);
        // Untracked for 300 ms: the next tracked sample restarts the track.
        for _ in 0..30 {
            let s = BodySample {
                tracked: false,
                ..sample(t)
            };
            assert!(f.on_sample(t, &s).0.is_none());
            t += period;
        }
        let (pose, v) = f.on_sample(t, &sample(t));
        assert_eq!(v, VisionVerdict::Sent { reset_counter: 1 });
        assert_eq!(pose.map(|p| p.reset_counter), Some(1));
        // Continuing: same counter.
        t += 25 * MS;
        assert_eq!(
            f.on_sample(t, &sample(t)).1,
            VisionVerdict::Sent { reset_counter: 1 }
        );
        // A short dropout (below the restart time) keeps the counter.
        t += 90 * MS;
        assert_eq!(
            f.on_sample(t, &sample(t)).1,
            VisionVerdict::Sent { reset_counter: 1 }
        );
        // Samples that were stale on arrival for a while: a restart too.
        t += 50 * MS;
        for _ in 0..20 {
            let late = sample(t - 150 * MS);
            assert_eq!(f.on_sample(t, &late).1, VisionVerdict::Stale);
            t += period;
        }
        assert_eq!(
            f.on_sample(t, &sample(t)).1,
            VisionVerdict::Sent { reset_counter: 2 }
        );
        assert_eq!(f.stats().restarts, 2);
    }

    #[test]
    fn the_reset_counter_wraps() {
        let mut f = fwd();
        let mut t = 1_000 * MS;
        for _ in 0..257 {
            f.on_sample(t, &sample(t));
            t += 200 * MS;
        }
        // 256 restarts after the first sample.
        assert_eq!(f.stats().restarts, 256);
        assert_eq!(f.reset_counter(), 0);
    }
}
