//! The flight recorder against a running SITL stack: `uam-recorder` joins
//! `uam sitl`'s stack as it would the vehicle's, is killed mid-flight, and
//! what it left on disk is compared with the launcher's own recording of
//! the same run; the launcher's recording carries Foxglove's view, whose
//! `/tf` chain reproduces the estimator's end-effector position.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use nix::sys::signal::Signal;
use serde_json::Value;
use uam_recorder::recover::{ReadMessage, read_tolerant};
use uam_system_tests::procs::{ChildGuard, RunningSitl, find_bin, start_sitl};

fn utc_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

fn json(m: &ReadMessage) -> Value {
    serde_json::from_slice(&m.data).unwrap()
}

/// `(seq, stamp_ns)` of every `state` of `msgs` logged before `until_ns`.
fn states_before(msgs: &[ReadMessage], until_ns: u64) -> BTreeSet<(u64, u64)> {
    msgs.iter()
        .filter(|m| m.channel.topic == "state" && m.log_time < until_ns)
        .map(|m| {
            let v = json(m);
            (
                v["header"]["seq"].as_u64().unwrap(),
                v["header"]["stamp_ns"].as_u64().unwrap(),
            )
        })
        .collect()
}

fn v3(v: &Value) -> Vector3<f64> {
    Vector3::new(
        v["x"].as_f64().unwrap(),
        v["y"].as_f64().unwrap(),
        v["z"].as_f64().unwrap(),
    )
}

/// The EE position in `world` composed from one `/tf` message.
fn ee_from_tf(tf: &Value) -> Vector3<f64> {
    let by_child: BTreeMap<&str, &Value> = tf["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| (t["child_frame_id"].as_str().unwrap(), t))
        .collect();
    // Walk up from `ee` to `world`, then apply the transforms top-down.
    let mut chain = Vec::new();
    let mut frame = "ee";
    while frame != "world" {
        let t = by_child
            .get(frame)
            .unwrap_or_else(|| panic!("no transform to `{frame}` in {tf}"));
        chain.push(*t);
        frame = t["parent_frame_id"].as_str().unwrap();
    }
    let mut p = Vector3::zeros();
    for t in chain {
        let r = &t["rotation"];
        let q = UnitQuaternion::from_quaternion(Quaternion::new(
            r["w"].as_f64().unwrap(),
            r["x"].as_f64().unwrap(),
            r["y"].as_f64().unwrap(),
            r["z"].as_f64().unwrap(),
        ));
        p = q * p + v3(&t["translation"]);
    }
    p
}

fn check_foxglove_view(recording: &Path) {
    let r = read_tolerant(recording).unwrap();
    assert!(r.complete, "the launcher closed its recording");
    let states: BTreeMap<u64, Value> = r
        .messages
        .iter()
        .filter(|m| m.channel.topic == "state")
        .map(|m| (m.log_time, json(m)))
        .collect();
    let tfs: Vec<&ReadMessage> = r
        .messages
        .iter()
        .filter(|m| m.channel.topic == "/tf")
        .collect();
    assert_eq!(tfs[0].channel.schema_name, "foxglove.FrameTransforms");
    // Nearly every state has its /tf (a copy may be dropped under load, never
    // the state itself).
    assert!(
        tfs.len() * 100 >= states.len() * 95,
        "{} /tf for {} states",
        tfs.len(),
        states.len()
    );
    let mut checked = 0;
    for m in tfs.iter().step_by(50) {
        let Some(s) = states.get(&m.log_time) else {
            continue;
        };
        if s["valid"] != 1 {
            continue;
        }
        let ee = ee_from_tf(&json(m));
        let want = Vector3::new(
            s["ee_position_w_m"][0].as_f64().unwrap(),
            s["ee_position_w_m"][1].as_f64().unwrap(),
            s["ee_position_w_m"][2].as_f64().unwrap(),
        );
        assert!(
            (ee - want).norm() < 1e-6,
            "/tf gives the EE at {ee:?}, the state says {want:?}"
        );
        checked += 1;
    }
    assert!(checked >= 20, "{checked} /tf checked");
    for topic in ["/ee", "/target", "/joints", "/scene", "/log", "/latency"] {
        assert!(
            r.messages.iter().any(|m| m.channel.topic == topic),
            "no {topic} in the recording"
        );
    }
    // The run's configuration travels with it.
    let names: Vec<&str> = r.metadata.iter().map(|(n, _)| n.as_str()).collect();
    for n in ["uam.run", "uam.airframe", "uam.scenario", "uam.recorder"] {
        assert!(names.contains(&n), "{names:?}");
    }
}

#[test]
fn a_recorder_killed_mid_flight_keeps_all_but_its_last_chunk_and_foxglove_sees_the_vehicle() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let rec_dir = tmp.path().join("recordings");
    let uam = find_bin("uam").unwrap_or_else(|e| panic!("{e}"));
    let recorder = find_bin("uam-recorder").unwrap_or_else(|e| panic!("{e}"));
    let RunningSitl {
        child: mut sitl,
        prefix,
        lines: rx,
    } = start_sitl(&uam, 4.0, &out, Duration::from_secs(120));
    let mut rec = ChildGuard::spawn(
        Command::new(&recorder)
            .args(["--ipc-prefix", &prefix])
            .args(["--set", &format!("recorder.dir={}", rec_dir.display())])
            // The test is about the kill, not the disk's free space.
            .args(["--set", "recorder.min_free_mb=16"])
            .env_remove("NOTIFY_SOCKET")
            .env_remove("WATCHDOG_USEC")
            .env_remove("UAM_AIRFRAME")
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    )
    .expect("start uam-recorder");
    // Into the approach (4x: 3 s of wall time is 12 s of sim time).
    std::thread::sleep(Duration::from_secs(3));
    let killed_at = utc_now_ns();
    rec.signal(Signal::SIGKILL).unwrap();
    let _ = rec.wait_timeout(Duration::from_secs(5));
    let status = sitl
        .wait_timeout(Duration::from_secs(180))
        .unwrap()
        .expect("uam sitl finishes");
    assert!(status.success(), "uam sitl ended {status}");
    // Drain the launcher's output so its thread ends.
    while rx.try_recv().is_ok() {}

    let files: Vec<_> = std::fs::read_dir(&rec_dir)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let killed = read_tolerant(&files[0]).unwrap();
    assert!(
        !killed.complete,
        "the recorder closed its file before the kill: {:?}",
        killed.metadata
    );
    let full = read_tolerant(&out.join("recording.mcap")).unwrap();
    // Every state the launcher logged up to a second before the kill is in
    // the killed recorder's file (from when it had subscribed).
    let first = killed
        .messages
        .iter()
        .find(|m| m.channel.topic == "state")
        .expect("the killed recorder wrote states")
        .log_time;
    let have = states_before(&killed.messages, u64::MAX);
    let want_after_start: BTreeSet<_> = full
        .messages
        .iter()
        .filter(|m| {
            m.channel.topic == "state"
                && m.log_time > first + 50_000_000
                && m.log_time < killed_at - 1_000_000_000
        })
        .map(|m| {
            let v = json(m);
            (
                v["header"]["seq"].as_u64().unwrap(),
                v["header"]["stamp_ns"].as_u64().unwrap(),
            )
        })
        .collect();
    assert!(
        want_after_start.len() > 500,
        "{} states in the window",
        want_after_start.len()
    );
    let missing: Vec<_> = want_after_start.difference(&have).collect();
    assert!(
        missing.is_empty(),
        "{} of {} states missing, e.g. {:?}",
        missing.len(),
        want_after_start.len(),
        &missing[..missing.len().min(5)]
    );
    // And nothing from after the kill.
    assert!(killed.messages.iter().all(|m| m.log_time <= killed_at));
    check_foxglove_view(&out.join("recording.mcap"));
}
