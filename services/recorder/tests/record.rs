//! `uam-recorder` as a process, against real iceoryx2 publishers: what a
//! SIGKILL leaves on disk, a clean stop, splitting within a budget, and a
//! full disk.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use nix::sys::signal::Signal;
use uam_msgs::{Health, PlannerStatus, ServiceState, UamState, topics};
use uam_recorder::recover::{read_tolerant, recover};
use uam_runtime::{Ipc, Publisher, Subscriber};
use uam_test_support::{ChildGuard, unique_prefix, wait_for};

struct Rig {
    child: ChildGuard,
    ipc: Ipc,
    health: Subscriber<Health>,
    state: Publisher<UamState>,
    status: Publisher<PlannerStatus>,
}

fn start(name: &str, dir: &Path, sets: &[&str]) -> Rig {
    let prefix = unique_prefix(name);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_uam-recorder"));
    cmd.args(["--ipc-prefix", &prefix])
        .args(["--set", &format!("recorder.dir={}", dir.display())])
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .env_remove("UAM_AIRFRAME")
        .env_remove("UAM_CLOCK")
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    for s in sets {
        cmd.args(["--set", s]);
    }
    let child = ChildGuard::spawn(&mut cmd).expect("run uam-recorder");
    let ipc = Ipc::new("recorder-test", &prefix).unwrap();
    let health = ipc.subscriber(&topics::health("recorder")).unwrap();
    let state = ipc.publisher(&topics::STATE).unwrap();
    let status = ipc.publisher(&topics::PLAN_STATUS).unwrap();
    let mut rig = Rig {
        child,
        ipc,
        health,
        state,
        status,
    };
    // Up once it reports health (its subscribers exist by then).
    assert!(
        rig.wait_health(Duration::from_secs(10), |_| true).is_some(),
        "no health from uam-recorder"
    );
    rig
}

impl Rig {
    fn wait_health(&mut self, timeout: Duration, f: impl Fn(&Health) -> bool) -> Option<Health> {
        wait_for(timeout, || {
            let mut hit = None;
            while let Some(h) = self.health.receive() {
                if f(&h.msg) {
                    hit = Some(h.msg);
                }
            }
            hit
        })
    }

    /// Publishes `n` states and statuses at about 500 Hz.
    fn publish(&mut self, n: u64) {
        for k in 0..n {
            let mut s = UamState::default();
            s.header.stamp_ns = uam_runtime::mono_ns();
            s.body_position_w_m = [k as f64, 0.5, 1.0];
            s.valid = 1;
            s.joint_count = 4;
            self.state.publish(s).unwrap();
            let mut p = PlannerStatus::default();
            p.header.stamp_ns = s.header.stamp_ns;
            p.ee_error_m = f64::NAN;
            self.status.publish(p).unwrap();
            std::thread::sleep(Duration::from_millis(2));
        }
        let _ = &self.ipc;
    }
}

fn mcap_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn states_in(r: &uam_recorder::recover::Recovered) -> Vec<f64> {
    r.messages
        .iter()
        .filter(|m| m.channel.topic == "state")
        .map(|m| {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            v["body_position_w_m"][0].as_f64().unwrap()
        })
        .collect()
}

#[test]
fn a_sigkill_loses_at_most_the_open_chunk_and_the_rest_is_recovered() {
    let dir = tempfile::tempdir().unwrap();
    let mut rig = start("kill", dir.path(), &["recorder.chunk_ms=200"]);
    rig.publish(1000);
    // Two and a half chunk periods: the chunks of those 1000 are on disk.
    std::thread::sleep(Duration::from_millis(500));
    // These are in the open chunk when the recorder dies.
    rig.publish(20);
    rig.child.signal(Signal::SIGKILL).unwrap();
    let _ = rig.child.wait_timeout(Duration::from_secs(5));
    let files = mcap_files(dir.path());
    assert_eq!(files.len(), 1, "{files:?}");
    let r = read_tolerant(&files[0]).unwrap();
    assert!(!r.complete, "a killed recorder cannot have closed its file");
    let xs = states_in(&r);
    // Everything published more than a chunk period (200 ms) before the
    // kill is on disk, in order, without gaps; of the last 20, what was in
    // the open chunk is gone.
    assert!((1000..1020).contains(&xs.len()), "{} states", xs.len());
    assert!(xs.iter().enumerate().all(|(k, x)| *x == (k % 1000) as f64));
    // Non-finite numbers are JSON null.
    let st = r
        .messages
        .iter()
        .find(|m| m.channel.topic == "plan/status")
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&st.data).unwrap();
    assert!(v["ee_error_m"].is_null());
    // log_time is UTC: within a minute of now.
    let now_utc = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let lt = r.messages[0].log_time;
    assert!(now_utc.abs_diff(lt) < 60_000_000_000, "log_time {lt}");
    // Run metadata is there.
    let run = &r.metadata.iter().find(|(n, _)| n == "uam.run").unwrap().1;
    assert!(run.contains_key("clock_utc_ns") && run.contains_key("host"));
    assert!(
        r.metadata
            .iter()
            .any(|(n, m)| n == "uam.airframe" && m["toml"].contains("[arm]"))
    );
    // The recovered file is whole: a strict reader reads all of it.
    let out = dir.path().join("recovered.mcap.out");
    let (n, cut) = recover(&files[0], &out).unwrap();
    assert!(cut.is_some());
    let bytes = std::fs::read(&out).unwrap();
    let mut strict = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        m.unwrap();
        strict += 1;
    }
    assert_eq!(strict, n);
    assert!(mcap::Summary::read(&bytes).unwrap().is_some());
}

#[test]
fn a_clean_stop_closes_the_file_with_its_counts() {
    let dir = tempfile::tempdir().unwrap();
    let mut rig = start("clean", dir.path(), &[]);
    rig.publish(300);
    let h = rig
        .wait_health(Duration::from_secs(5), |h| h.counters[0] >= 600)
        .expect("health counts the messages");
    assert_eq!(ServiceState::from_u64(h.state), ServiceState::Ok);
    assert!(
        rig.child
            .terminate(Duration::from_secs(5))
            .is_some_and(|s| s.success())
    );
    let files = mcap_files(dir.path());
    assert_eq!(files.len(), 1);
    let name = files[0].file_name().unwrap().to_string_lossy().to_string();
    assert!(
        name.starts_with("uam-20") && name.ends_with("Z.mcap"),
        "{name}"
    );
    let r = read_tolerant(&files[0]).unwrap();
    assert!(r.complete && r.cut.is_none());
    assert_eq!(states_in(&r).len(), 300);
    // Foxglove's view is in the same file, on its well-known schemas, each
    // message at the log_time of the state it was drawn from.
    for (topic, schema) in [
        ("/tf", "foxglove.FrameTransforms"),
        ("/ee", "foxglove.PoseInFrame"),
        ("/target", "foxglove.PoseInFrame"),
        ("/joints", "foxglove.JointStates"),
        ("/scene", "foxglove.SceneUpdate"),
    ] {
        let m = r
            .messages
            .iter()
            .find(|m| m.channel.topic == topic)
            .unwrap_or_else(|| panic!("no {topic}"));
        assert_eq!(m.channel.schema_name, schema);
    }
    let state_times: Vec<u64> = r
        .messages
        .iter()
        .filter(|m| m.channel.topic == "state")
        .map(|m| m.log_time)
        .collect();
    let tf: Vec<_> = r
        .messages
        .iter()
        .filter(|m| m.channel.topic == "/tf")
        .collect();
    assert_eq!(tf.len(), 300);
    for (m, t) in tf.iter().zip(&state_times) {
        assert_eq!(m.log_time, *t);
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let stamp = &v["transforms"][0]["timestamp"];
        let ns = stamp["sec"].as_u64().unwrap() * 1_000_000_000 + stamp["nsec"].as_u64().unwrap();
        assert_eq!(ns, *t);
    }
    let counts = &r
        .metadata
        .iter()
        .find(|(n, _)| n == "uam.recorder")
        .unwrap()
        .1;
    let st: serde_json::Value = serde_json::from_str(&counts["state"]).unwrap();
    assert_eq!(st["written"], 300);
    assert_eq!(st["lost"], 0);
}

#[test]
fn files_split_by_size_and_the_oldest_go_beyond_the_budget() {
    let dir = tempfile::tempdir().unwrap();
    // About 2 KB of JSON per state: a 0.05 MB file holds ~25 of them.
    let mut rig = start(
        "split",
        dir.path(),
        &[
            "recorder.split_mb=0.05",
            "recorder.budget_mb=0.2",
            "recorder.chunk_ms=50",
            "recorder.compression=none",
        ],
    );
    rig.publish(600);
    let h = rig
        .wait_health(Duration::from_secs(5), |h| h.counters[0] >= 1200)
        .expect("all written");
    assert!(h.counters[2] >= 5, "files {}", h.counters[2]);
    assert!(h.counters[5] >= 1, "deleted {}", h.counters[5]);
    assert!(rig.child.terminate(Duration::from_secs(5)).is_some());
    let files = mcap_files(dir.path());
    let total: u64 = files.iter().map(|f| f.metadata().unwrap().len()).sum();
    assert!(total <= 260_000, "{total} bytes in {} files", files.len());
    // Each kept file is whole and starts with the run metadata.
    for f in &files {
        let r = read_tolerant(f).unwrap();
        assert!(r.complete, "{}", f.display());
        assert_eq!(r.metadata[0].0, "uam.run");
    }
}

#[test]
fn a_full_disk_stops_recording_says_so_and_keeps_draining_the_topics() {
    let dir = tempfile::tempdir().unwrap();
    // More free space asked for than any disk has.
    let mut rig = start("full", dir.path(), &["recorder.min_free_mb=1e12"]);
    rig.publish(300);
    // Every one of the 600 messages (and the view drawn from them) was taken
    // from its topic and counted as dropped for the disk: the recorder kept
    // draining (its subscribers' buffers hold 16), nothing was written.
    let h = rig
        .wait_health(Duration::from_secs(5), |h| h.counters[1] >= 600)
        .expect("all 600 counted as missing");
    assert_eq!(ServiceState::from_u64(h.state), ServiceState::Degraded);
    assert!(
        h.detail.as_str().contains("disk full"),
        "{}",
        h.detail.as_str()
    );
    assert_eq!(h.counters[6], 1, "stopped");
    assert_eq!(h.counters[0], 0, "written");
    assert!(mcap_files(dir.path()).is_empty());
}
