//! `uam top --zenoh` and `uam echo --zenoh` as processes against two
//! vehicles that a Zenoh session of the test plays (the bridge's wire
//! format: fixed layout, layout attachment, HLC timestamps), over loopback,
//! with no shared memory involved.
#![cfg(feature = "zenoh")]

use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use uam_config::Zenoh;
use uam_msgs::{Health, Message, NodeId, ServiceState, Text, UamState};
use uam_test_support::{ChildGuard, unique_prefix};
use uam_zenoh_bridge::zenoh::{self, Wait};
use uam_zenoh_bridge::{key, session, wire};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn put<T: Message>(s: &zenoh::Session, p: &zenoh::pubsub::Publisher<'_>, m: &T) {
    p.put(wire::encode(m))
        .attachment(wire::attachment_of::<T>())
        .timestamp(s.new_timestamp())
        .wait()
        .unwrap();
}

/// Two vehicles: state at 120 Hz, health/planner at 10 Hz each, until stopped.
fn vehicles(s: zenoh::Session, names: [String; 2], stop: Arc<AtomicBool>) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let pubs: Vec<_> = names
            .iter()
            .map(|v| {
                (
                    s.declare_publisher(key::key_expr(v, "state"))
                        .wait()
                        .unwrap(),
                    s.declare_publisher(key::key_expr(v, "health/planner"))
                        .wait()
                        .unwrap(),
                )
            })
            .collect();
        let mut next = Instant::now();
        let mut n = 0u64;
        while !stop.load(Ordering::Relaxed) {
            for (i, (state, health)) in pubs.iter().enumerate() {
                let mut m = UamState::default();
                m.header.seq = n;
                m.body_position_w_m = [i as f64, 0.5, 1.0];
                put(&s, state, &m);
                if n.is_multiple_of(12) {
                    let mut h = Health::default();
                    h.header.seq = n / 12;
                    h.node_id = NodeId::Planner as u64;
                    h.state = ServiceState::Ok as u64;
                    h.detail = Text::new("steady");
                    put(&s, health, &h);
                }
            }
            n += 1;
            next += Duration::from_secs_f64(1.0 / 120.0);
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
        }
    })
}

struct Setup {
    _dir: tempfile::TempDir,
    cfg: String,
    endpoint: String,
    names: [String; 2],
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Setup {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let cfg = dir.path().join("zenoh.json5");
        std::fs::write(&cfg, "{ scouting: { multicast: { enabled: false } } }\n").unwrap();
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let s = session::open(&Zenoh {
            listen: vec![endpoint.clone()],
            config_file: cfg.display().to_string(),
            ..Zenoh::default()
        })
        .unwrap();
        let tag = unique_prefix("g").replace('-', "_");
        let names = [format!("{tag}_a"), format!("{tag}_b")];
        let stop = Arc::new(AtomicBool::new(false));
        let thread = Some(vehicles(s, names.clone(), stop.clone()));
        Setup {
            cfg: cfg.display().to_string(),
            _dir: dir,
            endpoint,
            names,
            stop,
            thread,
        }
    }

    fn uam(&self, args: &[&str]) -> std::process::Output {
        let mut c = Command::new(env!("CARGO_BIN_EXE_uam"));
        c.args(args)
            .args(["--zenoh", &self.endpoint, "--zenoh-config", &self.cfg])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = ChildGuard::spawn(&mut c).unwrap();
        child
            .wait_output(Duration::from_secs(30))
            .unwrap()
            .expect("uam did not finish in 30 s")
    }
}

impl Drop for Setup {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[test]
fn top_over_zenoh_sees_both_vehicles_their_rates_and_health() {
    let s = Setup::new();
    let out = s.uam(&["top", "--once", "--json", "--window", "3"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    for name in &s.names {
        let veh = &v["vehicles"][name];
        let rate = veh["topics"]["state"]["rate_hz"].as_f64().unwrap_or(0.0);
        assert!(
            (60.0..200.0).contains(&rate),
            "{name} state at {rate} Hz: {v}"
        );
        let age = &veh["topics"]["state"]["age_us"];
        assert!(age["count"].as_u64().unwrap_or(0) > 100, "{age}");
        assert!(age["max_us"].as_f64().unwrap() <= 500_000.0, "{age}");
        assert_eq!(veh["services"]["planner"]["state"], "ok", "{v}");
        assert_eq!(veh["services"]["planner"]["detail"], "steady", "{v}");
    }
    assert_eq!(v["dropped"]["stale"], 0, "{v}");
}

#[test]
fn echo_over_zenoh_prints_one_vehicles_topic_and_refuses_a_topic_without_vehicle() {
    let s = Setup::new();
    let what = format!("{}/state", s.names[1]);
    let out = s.uam(&["echo", "--json", "--count", "3", &what]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3, "{text}");
    for w in lines.windows(2) {
        assert!(w[1]["header"]["seq"].as_u64() > w[0]["header"]["seq"].as_u64());
    }
    assert_eq!(
        lines[0]["body_position_w_m"],
        serde_json::json!([1.0, 0.5, 1.0])
    );
    let out = s.uam(&["echo", "--count", "1", "state"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("VEHICLE/TOPIC"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
