//! External vision off the wire: the real bridge binary takes `mocap/body`
//! from shared memory and sends ODOMETRY to a UDP socket standing in for
//! PX4. The frame, the quaternion convention (FRD body in NED), the time,
//! the reset counter and what is never sent are checked against poses
//! computed by hand.

mod common;

use std::collections::HashSet;
use std::f64::consts::FRAC_PI_2;
use std::time::{Duration, Instant};

use common::*;
use uam_mavlink_link::mavlink::dialects::common::{
    MavEstimatorType, MavFrame, MavMessage, ODOMETRY_DATA,
};
use uam_mavlink_link::{LinkConfig, MavLink};
use uam_msgs::{Header, MocapPose, topics};
use uam_runtime::{Ipc, Publisher, mono_ns};

const BRIDGE: &str = env!("CARGO_BIN_EXE_uam-mavlink-bridge");
const MS: u64 = 1_000_000;

/// ZYX (roll φ, pitch θ, yaw ψ) to `[w, x, y, z]`, written out by hand.
fn zyx_quat(phi: f64, theta: f64, psi: f64) -> [f64; 4] {
    let (sr, cr) = (phi / 2.0).sin_cos();
    let (sp, cp) = (theta / 2.0).sin_cos();
    let (sy, cy) = (psi / 2.0).sin_cos();
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

fn same_rotation(got: [f32; 4], want: [f64; 4]) -> bool {
    // q and −q are the same rotation.
    let dot: f64 = got.iter().zip(want).map(|(a, b)| f64::from(*a) * b).sum();
    (dot.abs() - 1.0).abs() < 1e-5
}

struct Rig {
    /// The autopilot's side: a UDP socket the bridge sends to.
    px4: MavLink,
    _bridge: ChildGuard,
    mocap: Publisher<MocapPose>,
    seq: u64,
    _ipc: Ipc,
}

impl Rig {
    fn new() -> Self {
        let prefix = unique_prefix("vision");
        let px4 = MavLink::open(&LinkConfig::new("udpin:127.0.0.1:0", 1, 1)).expect("socket");
        let port = px4.local_addr().expect("bound").port();
        let ipc = Ipc::new("test-mocap", &prefix).unwrap();
        let mocap = ipc.publisher(&topics::MOCAP_BODY).unwrap();
        let bridge = spawn_bridge(BRIDGE, &prefix, port, &[]);
        Self {
            px4,
            _bridge: bridge,
            mocap,
            seq: 0,
            _ipc: ipc,
        }
    }

    /// Publishes one body sample stamped `stamp_ns`.
    fn publish(&mut self, stamp_ns: u64, p: [f64; 3], rpy: [f64; 3], tracked: bool) {
        self.seq += 1;
        self.mocap
            .publish(MocapPose {
                header: Header {
                    seq: self.seq,
                    stamp_ns,
                    ..Default::default()
                },
                position_w_m: p,
                rpy_rad: rpy,
                tracked: u64::from(tracked),
            })
            .unwrap();
    }

    /// Every ODOMETRY received within `d`.
    fn odometry_for(&self, d: Duration) -> Vec<ODOMETRY_DATA> {
        let end = Instant::now() + d;
        let mut out = Vec::new();
        while Instant::now() < end {
            if let Ok(Some((_, MavMessage::ODOMETRY(o)))) =
                self.px4.recv_timeout(Duration::from_millis(5))
            {
                out.push(o);
            }
        }
        out
    }

    /// Publishes the pose every 10 ms, stamped now, for `d`; returns the
    /// stamps (µs) and the ODOMETRY that came back meanwhile.
    fn stream(
        &mut self,
        d: Duration,
        p: [f64; 3],
        rpy: [f64; 3],
        tracked: bool,
    ) -> (HashSet<u64>, Vec<ODOMETRY_DATA>) {
        let end = Instant::now() + d;
        let mut stamps = HashSet::new();
        let mut got = Vec::new();
        while Instant::now() < end {
            let t = mono_ns();
            stamps.insert(t / 1_000);
            self.publish(t, p, rpy, tracked);
            got.extend(self.odometry_for(Duration::from_millis(10)));
        }
        (stamps, got)
    }
}

#[test]
fn the_mocap_pose_reaches_px4_as_frd_odometry_with_a_reset_counter() {
    let mut rig = Rig::new();
    // 1. A body at ENU (1, 2, 3) facing north (yaw 90° ENU): NED x = 2,
    //    y = 1, z = −3, yaw 0 (the identity quaternion). Until the bridge is up.
    let north = [0.0, 0.0, FRAC_PI_2];
    let mut first = None;
    let start = Instant::now();
    while first.is_none() && start.elapsed() < Duration::from_secs(20) {
        let (stamps, got) = rig.stream(Duration::from_millis(100), [1.0, 2.0, 3.0], north, true);
        first = got.into_iter().find(|o| stamps.contains(&o.time_usec));
    }
    let o = first.expect("an ODOMETRY for a published sample");
    assert_eq!(o.frame_id, MavFrame::MAV_FRAME_LOCAL_FRD);
    assert_eq!(o.child_frame_id, MavFrame::MAV_FRAME_BODY_FRD);
    assert_eq!(
        o.estimator_type,
        MavEstimatorType::MAV_ESTIMATOR_TYPE_VISION
    );
    assert_eq!((o.x, o.y, o.z), (2.0, 1.0, -3.0));
    assert!(same_rotation(o.q, [1.0, 0.0, 0.0, 0.0]), "{:?}", o.q);
    assert!(o.vx.is_nan() && o.vy.is_nan() && o.vz.is_nan());
    assert!(o.rollspeed.is_nan() && o.yawspeed.is_nan());
    assert!(o.pose_covariance[0].is_nan() && o.velocity_covariance[0].is_nan());
    assert_eq!((o.reset_counter, o.quality), (0, 100));

    // 2. Roll 0.1, pitch 0.2 (nose down in FLU), facing east (yaw 0 ENU):
    //    in NED/FRD roll 0.1, pitch −0.2, yaw +90°.
    let (stamps, got) = rig.stream(
        Duration::from_millis(500),
        [-1.0, 0.5, 1.2],
        [0.1, 0.2, 0.0],
        true,
    );
    let mine: Vec<_> = got
        .iter()
        .filter(|o| stamps.contains(&o.time_usec))
        .collect();
    assert!(mine.len() >= 10, "{} of {} sent", mine.len(), stamps.len());
    // Capped at 50 Hz (mavlink.odometry_rate_hz) on average, by sample time.
    let first = mine.iter().map(|o| o.time_usec).min().unwrap_or(0);
    let last = mine.iter().map(|o| o.time_usec).max().unwrap_or(0);
    assert!(
        mine.len() as u64 <= (last - first) / 20_000 + 2,
        "{} sent over {} µs",
        mine.len(),
        last - first
    );
    let want = zyx_quat(0.1, -0.2, FRAC_PI_2);
    for o in &mine {
        assert_eq!((o.x, o.y, o.z), (0.5, -1.0, -1.2));
        assert!(same_rotation(o.q, want), "{:?} vs {want:?}", o.q);
        assert_eq!(o.reset_counter, 0);
    }

    // 3. Never sent: untracked, stale (older than timeouts.mocap_ms) or
    //    future-stamped samples. The body is lost for 400 ms.
    let now = mono_ns();
    rig.publish(now - 500 * MS, [5.0; 3], north, true);
    rig.publish(now + 500 * MS, [6.0; 3], north, true);
    let (_, got) = rig.stream(Duration::from_millis(400), [7.0; 3], north, false);
    let got: Vec<_> = got
        .into_iter()
        .chain(rig.odometry_for(Duration::from_millis(50)))
        .collect();
    assert!(
        got.iter().all(|o| o.x != 5.0 && o.x != 6.0 && o.x != 7.0),
        "an unusable sample went out: {got:?}"
    );

    // 4. Tracked again after the gap: the track restarted, reset counter 1.
    let (stamps, got) = rig.stream(Duration::from_millis(300), [1.0, 2.0, 3.0], north, true);
    let mine: Vec<_> = got
        .iter()
        .filter(|o| stamps.contains(&o.time_usec))
        .collect();
    assert!(!mine.is_empty());
    assert!(mine.iter().all(|o| o.reset_counter == 1), "{mine:?}");
}
