//! A harness that runs the real estimator and planner binaries on a fresh
//! IPC prefix and plays scripted mocap, joint and autopilot messages.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Stdio};

use uam_msgs::{AutopilotState, JointState, MocapPose, NodeId, topics};
use uam_runtime::{Ipc, Publisher, mono_ns, trace};

pub use uam_test_support::{ChildGuard, unique_prefix};

/// The planner binary (built by cargo for this crate) and the estimator
/// binary, which must sit next to it in the same target directory.
pub fn binaries(planner: &str) -> (PathBuf, PathBuf) {
    let planner = PathBuf::from(planner);
    let dir = planner.parent().map(PathBuf::from).unwrap_or_default();
    let estimator = dir.join("uam-estimator");
    assert!(
        estimator.exists(),
        "{} is missing: build the estimator into the same target directory first \
         (`cargo build -p uam-estimator`, `cargo build --release -p uam-estimator` for benches, \
         or `cargo test --workspace`)",
        estimator.display()
    );
    (planner, estimator)
}

/// Spawns a service binary on the prefix, with the shipped airframe.
pub fn spawn(bin: &PathBuf, prefix: &str, args: &[&str]) -> ChildGuard {
    let mut cmd = Command::new(bin);
    cmd.args(["--ipc-prefix", prefix])
        .args(args)
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .env_remove("UAM_AIRFRAME")
        .env_remove("UAM_SCENARIO")
        .env("UAM_CLOCK", "monotonic")
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    ChildGuard::spawn(&mut cmd).expect("spawn service")
}

/// The scripted sources: body hovering at `body`, a target moving at
/// `target_v` from `target0`, a fixed arm posture, a level autopilot.
pub struct Sources {
    body: Publisher<MocapPose>,
    target: Publisher<MocapPose>,
    joints: Publisher<JointState>,
    autopilot: Publisher<AutopilotState>,
    /// Body position, m.
    pub body_pos: [f64; 3],
    /// Target position at t = 0, m.
    pub target0: [f64; 3],
    /// Target velocity, m/s.
    pub target_v: [f64; 3],
    /// Joint positions, rad.
    pub q: [f64; 4],
    start_ns: u64,
    n: u64,
}

impl Sources {
    /// Publishers on `ipc`.
    pub fn new(ipc: &Ipc) -> Self {
        Sources {
            body: ipc.publisher(&topics::MOCAP_BODY).expect("body pub"),
            target: ipc.publisher(&topics::MOCAP_TARGET).expect("target pub"),
            joints: ipc.publisher(&topics::ARM_JOINT_STATE).expect("joints pub"),
            autopilot: ipc
                .publisher(&topics::AUTOPILOT_STATE)
                .expect("autopilot pub"),
            body_pos: [0.0, 0.0, 1.0],
            target0: [2.6, 0.0, 0.75],
            target_v: [0.1, 0.0, 0.0],
            q: [0.0, 0.3, 0.2, 0.0],
            start_ns: mono_ns(),
            n: 0,
        }
    }

    /// Publishes one cycle: joints, autopilot (every other cycle), target, then body.
    /// Returns the body sample's monotonic stamp.
    pub fn tick(&mut self) -> u64 {
        let now = mono_ns();
        let t = now.saturating_sub(self.start_ns) as f64 * 1e-9;
        let mut j = JointState {
            count: 4,
            servo_ok_mask: 0xf,
            ..Default::default()
        };
        j.q_rad[..4].copy_from_slice(&self.q);
        j.header.stamp_ns = now;
        j.header.trace = trace::start(self.n, NodeId::Tool, now, now);
        let _ = self.joints.publish(j);
        if self.n.is_multiple_of(2) {
            let mut a = AutopilotState {
                attitude_valid: 1,
                position_valid: 1,
                heartbeat_ok: 1,
                ..Default::default()
            };
            a.header.stamp_ns = now;
            a.header.trace = trace::start(self.n, NodeId::Tool, now, now);
            let _ = self.autopilot.publish(a);
        }
        let tp = [0, 1, 2].map(|i| self.target0[i] + self.target_v[i] * t);
        let mut m = MocapPose {
            position_w_m: tp,
            tracked: 1,
            ..Default::default()
        };
        m.header.stamp_ns = now;
        m.header.trace = trace::start(self.n, NodeId::Tool, now, mono_ns());
        let _ = self.target.publish(m);
        let stamp = mono_ns();
        let mut b = MocapPose {
            position_w_m: self.body_pos,
            tracked: 1,
            ..Default::default()
        };
        b.header.stamp_ns = stamp;
        b.header.trace = trace::start(self.n, NodeId::Tool, stamp, mono_ns());
        let _ = self.body.publish(b);
        self.n += 1;
        stamp
    }
}

/// CPU time (user + system) of a process so far, s, from `/proc/<pid>/stat`.
pub fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which is in parentheses and may hold spaces).
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    // /proc reports clock ticks of USER_HZ, which Linux fixes at 100.
    Some((utime + stime) / 100.0)
}
