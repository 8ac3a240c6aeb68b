//! The emulated autopilot's position estimate without GPS: external vision.
//!
//! Indoors PX4's EKF2 has a position only from external vision (EV): the
//! ODOMETRY the companion sends ([`uam_mavlink_link::parse_vision_odometry`]
//! takes what EKF2 would fuse). This module keeps the newest EV sample and
//! says whether it is fresh; [`crate::Px4Emulator`] uses that to gate the
//! modes that need a position and to fail safe when it goes.
//!
//! Freshness: EKF2 starts EV fusion only on samples less than
//! `EV_MAX_INTERVAL` (200 ms) apart and stops fusing once the newest is
//! older than `2 × EV_MAX_INTERVAL` (400 ms; `ev_control.cpp`, `common.h`).
//! It then dead-reckons on the IMU, and the local position stays valid until
//! no aiding source has been fused for `EKF2_NOAID_TOUT` (5 s by default;
//! earlier only if its accuracy passes `COM_POS_FS_EPH`, which a short gap
//! does not). The emulator takes the position estimate as valid from the
//! first EV sample until the newest is older than [`EvConfig::timeout_ns`]
//! (5 s by default): a mocap dropout or a bridge restart of a fraction of a
//! second does not make PX4 fail safe, a lost mocap system does.
//!
//! How far it is emulated: the local position the autopilot streams
//! (LOCAL_POSITION_NED, ODOMETRY) is the last EV position, as EKF2's would be
//! once it converged; velocity and attitude are the plant's truth, as an
//! IMU-aided estimate would give. No filter, no delay compensation.

use uam_mavlink_link::VisionPose;

/// External-vision settings of the emulated autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvConfig {
    /// PX4 without GPS: modes that need a position (POSCTL, OFFBOARD, the
    /// AUTO modes) need fresh EV; without it they are refused, arming in
    /// them too, and an armed vehicle in them fails safe. `true` by default.
    /// `false`: the position estimate is always valid (GPS outdoors, or a
    /// test that does not send EV).
    pub required: bool,
    /// The position estimate is lost once the newest EV sample arrived
    /// longer ago than this, ns (5 s: PX4's `EKF2_NOAID_TOUT`).
    pub timeout_ns: u64,
}

impl Default for EvConfig {
    fn default() -> Self {
        Self {
            required: true,
            timeout_ns: 5_000_000_000,
        }
    }
}

impl EvConfig {
    /// EV not needed: the position estimate is always valid.
    pub fn not_required() -> Self {
        Self {
            required: false,
            ..Self::default()
        }
    }
}

/// The newest external-vision sample and its freshness.
#[derive(Debug, Clone, Default)]
pub struct EvState {
    last: Option<(u64, VisionPose)>,
}

impl EvState {
    /// A sample received at `now_ns`.
    pub fn on_sample(&mut self, now_ns: u64, pose: VisionPose) {
        self.last = Some((now_ns, pose));
    }

    /// The newest sample and when it arrived, ns.
    pub fn last(&self) -> Option<(u64, VisionPose)> {
        self.last
    }

    /// Whether the newest sample arrived within `timeout_ns` before `now_ns`.
    pub fn fresh(&self, now_ns: u64, timeout_ns: u64) -> bool {
        self.last
            .is_some_and(|(t, _)| now_ns.saturating_sub(t) <= timeout_ns)
    }
}
