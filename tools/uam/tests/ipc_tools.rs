//! `uam echo`, `uam top` and `uam trace live` against publishers run by the test.

use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use uam_msgs::{Health, Hop, HopTrace, NodeId, ServiceState, Text, UamState, topics};
use uam_runtime::{Ipc, mono_ns};
use uam_test_support::{ChildGuard, unique_prefix};

fn uam(args: &[&str]) -> ChildGuard {
    ChildGuard::spawn(
        Command::new(env!("CARGO_BIN_EXE_uam"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    )
    .unwrap()
}

fn hop_trace(id: u64, sink: NodeId) -> HopTrace {
    let now = mono_ns();
    let mut h = HopTrace::default();
    let t = &mut h.header.trace;
    *t = uam_runtime::trace::start(id, NodeId::Simulator, now - 900_000, now - 880_000);
    *t = uam_runtime::trace::forward(t, NodeId::Estimator, now - 800_000, now - 700_000);
    *t = uam_runtime::trace::forward(t, NodeId::Planner, now - 650_000, now - 300_000);
    *t = uam_runtime::trace::forward(t, sink, now - 250_000, now - 50_000);
    h.sink = sink as u64;
    h.wire_ns = now - 50_000;
    h
}

/// Publishes at fixed rates until stopped: state 100 Hz, mocap/body 50 Hz,
/// trace/hops from two publishers at 25 Hz each, health/planner 10 Hz.
fn publish(prefix: String, stop: Arc<AtomicBool>) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let ipc = Ipc::new("tpub", &prefix).unwrap();
        let mut state = ipc.publisher(&topics::STATE).unwrap();
        let mut mocap = ipc.publisher(&topics::MOCAP_BODY).unwrap();
        let mut arm = ipc.publisher(&topics::TRACE_HOPS).unwrap();
        let mut mav = ipc.publisher(&topics::TRACE_HOPS).unwrap();
        let mut health = ipc.publisher(&topics::health("planner")).unwrap();
        let mut next = Instant::now();
        let mut k: u64 = 0;
        while !stop.load(Ordering::Relaxed) {
            let mut s = UamState {
                joint_count: 4,
                valid: 1,
                ..Default::default()
            };
            s.body_position_w_m = [k as f64, 2.0, 3.0];
            s.header.stamp_ns = mono_ns();
            state.publish(s).unwrap();
            if k.is_multiple_of(2) {
                mocap.publish(Default::default()).unwrap();
            }
            if k.is_multiple_of(4) {
                arm.publish(hop_trace(k, NodeId::ArmDriver)).unwrap();
                mav.publish(hop_trace(k, NodeId::MavlinkBridge)).unwrap();
            }
            if k.is_multiple_of(10) {
                health
                    .publish(Health {
                        node_id: NodeId::Planner as u64,
                        state: ServiceState::Degraded as u64,
                        detail: Text::new("test detail"),
                        counters: uam_msgs::counters::Planner {
                            published: 3,
                            ..Default::default()
                        }
                        .to_slots(),
                        ..Default::default()
                    })
                    .unwrap();
            }
            k += 1;
            // Missed periods are skipped, not caught up in a burst.
            next += Duration::from_millis(10);
            match next.checked_duration_since(Instant::now()) {
                Some(d) => std::thread::sleep(d),
                None => next = Instant::now(),
            }
        }
    })
}

struct Publishing(Arc<AtomicBool>, Option<JoinHandle<()>>);
impl Publishing {
    fn start(prefix: &str) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let h = publish(prefix.to_string(), stop.clone());
        Publishing(stop, Some(h))
    }
}
impl Drop for Publishing {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
        if let Some(h) = self.1.take() {
            let _ = h.join();
        }
    }
}

fn wait_output(mut k: ChildGuard, limit: Duration) -> std::process::Output {
    k.wait_output(limit)
        .unwrap()
        .expect("the command did not finish")
}

#[test]
fn echo_prints_decoded_messages() {
    let p = unique_prefix("echo");
    let child = uam(&[
        "echo",
        "state",
        "--json",
        "--count",
        "3",
        "--ipc-prefix",
        &p,
    ]);
    std::thread::sleep(Duration::from_millis(300));
    let _pubs = Publishing::start(&p);
    let out = wait_output(child, Duration::from_secs(20));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3, "{text}");
    let mut last = None;
    for v in &lines {
        assert_eq!(v["joint_count"], 4);
        assert_eq!(v["body_position_w_m"][1], 2.0);
        let seq = v["header"]["seq"].as_u64().unwrap();
        assert!(last.is_none_or(|l| seq > l));
        last = Some(seq);
    }

    let plain = uam(&["echo", "health/planner", "--count", "1", "--ipc-prefix", &p]);
    let out = wait_output(plain, Duration::from_secs(20));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.starts_with("--- health/planner seq "), "{text}");
    assert!(text.contains("\"detail\": \"test detail\""), "{text}");
    assert!(text.contains("\"counters_named\""), "{text}");
    assert!(text.contains("\"published\": 3"), "{text}");
}

#[test]
fn echo_rejects_unknown_topics() {
    let out = wait_output(uam(&["echo", "no/such"]), Duration::from_secs(10));
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown topic `no/such`") && err.contains("plan/status"),
        "{err}"
    );
}

fn rate(v: &serde_json::Value, topic: &str) -> f64 {
    v["topics"][topic]["rate_hz"].as_f64().unwrap()
}

#[test]
fn top_reports_rates_hops_and_health() {
    let p = unique_prefix("top");
    let _pubs = Publishing::start(&p);
    std::thread::sleep(Duration::from_millis(300));
    let expected = [
        ("state", 100.0),
        ("mocap/body", 50.0),
        ("trace/hops", 50.0),
        ("health/planner", 10.0),
    ];
    let within = |v: &serde_json::Value| {
        expected
            .iter()
            .all(|(t, hz)| (rate(v, t) - hz).abs() <= 0.1 * hz)
    };
    // One retry: a heavily loaded machine can stall the publishing thread
    // for a good part of the window.
    let mut v = serde_json::Value::Null;
    for _ in 0..2 {
        let child = uam(&[
            "top",
            "--once",
            "--json",
            "--window",
            "2",
            "--ipc-prefix",
            &p,
        ]);
        let out = wait_output(child, Duration::from_secs(30));
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        v = serde_json::from_slice(&out.stdout).unwrap();
        if within(&v) {
            break;
        }
    }
    for (topic, hz) in expected {
        let r = rate(&v, topic);
        assert!((r - hz).abs() <= 0.1 * hz, "{topic}: {r} Hz, want {hz}");
        assert_eq!(v["topics"][topic]["lost"], 0, "{topic}");
    }
    assert_eq!(v["topics"]["trace/hops"]["publishers"], 2);
    assert_eq!(v["topics"]["trace/hops"]["heard"], 2);
    assert_eq!(v["topics"]["state"]["publishers"], 1);
    assert_eq!(v["topics"]["state"]["heard"], 1);
    assert_eq!(v["topics"]["plan/status"]["heard"], 0);
    assert_eq!(v["topics"]["state"]["subscribers"], 0);
    assert_eq!(rate(&v, "plan/status"), 0.0);
    for t in topics::ALL.iter().map(|(n, _)| *n) {
        assert!(v["topics"][t].is_object(), "{t} missing");
    }
    // Hops: 100 µs estimator processing, 50 µs planner→sink transport.
    let est = &v["hops"]["estimator.processing"];
    assert!(est["count"].as_u64().unwrap() >= 40, "{est}");
    assert!((est["p50_us"].as_f64().unwrap() - 100.0).abs() < 1e-6);
    let tx = &v["hops"]["mavlink-bridge.transport"];
    assert!((tx["max_us"].as_f64().unwrap() - 50.0).abs() < 1e-6, "{tx}");
    assert!(
        v["hops"]["arm-driver.processing"]["count"]
            .as_u64()
            .unwrap()
            >= 40
    );
    let e2e = &v["end_to_end"];
    assert!(
        (e2e["p99_us"].as_f64().unwrap() - 850.0).abs() < 1e-6,
        "{e2e}"
    );
    assert!(e2e["by_sink"]["arm-driver"]["count"].as_u64().unwrap() >= 40);
    let planner = &v["services"]["planner"];
    assert_eq!(planner["state"], "degraded");
    assert_eq!(planner["detail"], "test detail");
    assert!(planner["health_age_ms"].as_f64().unwrap() < 500.0);
    assert_eq!(v["services"]["estimator"]["state"], "unknown");
}

#[test]
fn trace_live_writes_flows() {
    let p = unique_prefix("trace");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("t.json");
    let child = uam(&[
        "trace",
        "live",
        "--seconds",
        "1.5",
        "--out",
        file.to_str().unwrap(),
        "--ipc-prefix",
        &p,
    ]);
    std::thread::sleep(Duration::from_millis(200));
    let _pubs = Publishing::start(&p);
    let out = wait_output(child, Duration::from_secs(20));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    let ev = v["traceEvents"].as_array().unwrap();
    let count = |ph: &str| ev.iter().filter(|e| e["ph"] == ph).count();
    assert!(count("X") >= 20, "{} spans", count("X"));
    assert!(count("s") > 0 && count("s") == count("f"));
}

#[test]
fn hop_fixture_is_consistent() {
    let h = hop_trace(1, NodeId::ArmDriver);
    let hops: &[Hop] = h.header.trace.hops();
    assert_eq!(hops.len(), 4);
    assert!(hops.windows(2).all(|w| w[0].send_ns <= w[1].recv_ns));
}
