//! The bridge as a process between a stack's shared memory and a ground
//! session: over loopback, and (as root) across a veth pair into a network
//! namespace, with a link cut.
#![cfg(feature = "zenoh")]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use uam_config::Zenoh;
use uam_msgs::{Health, NodeId, Topic, UamState, counters, topics};
use uam_runtime::{Ipc, mono_ns, node_name};
use uam_test_support::{ChildGuard, unique_prefix, wait_for};
use uam_zenoh_bridge::ground::{Arrival, Ground};
use uam_zenoh_bridge::netns::VethNs;
use uam_zenoh_bridge::{Drop, Freshness, key, session, wire};
use zenoh::Wait;

const MAX_AGE_MS: f64 = 500.0;

/// A Zenoh JSON5 file that turns multicast scouting off, so that parallel
/// tests find only the endpoints they name.
fn config_file(dir: &Path) -> PathBuf {
    let p = dir.join("zenoh.json5");
    std::fs::write(&p, "{ scouting: { multicast: { enabled: false } } }\n").unwrap();
    p
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Starts `uam-zenoh-bridge` (through `wrap`, e.g. `ip netns exec`) with
/// the airframe overrides `sets`.
fn start_bridge(mut cmd: Command, prefix: &str, sets: &[String]) -> ChildGuard {
    cmd.arg("--ipc-prefix").arg(prefix);
    for s in sets {
        cmd.arg("--set").arg(s);
    }
    cmd.stdout(Stdio::null()).stderr(Stdio::inherit());
    ChildGuard::spawn(&mut cmd).expect("spawn uam-zenoh-bridge")
}

fn bridge_exe() -> &'static str {
    env!("CARGO_BIN_EXE_uam-zenoh-bridge")
}

/// A ground session that connects to `endpoint`.
fn ground_session(cfg: &Path, endpoint: &str) -> zenoh::Session {
    let z = Zenoh {
        connect: vec![endpoint.to_string()],
        config_file: cfg.display().to_string(),
        ..Zenoh::default()
    };
    session::open(&z).unwrap()
}

/// Publishes `state` at 120 Hz on the stack `prefix` (stamped with the
/// monotonic clock, which the whole machine shares) until dropped.
struct StatePublisher {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<u64>>,
}

impl StatePublisher {
    fn start(prefix: &str) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let (s, prefix) = (stop.clone(), prefix.to_string());
        let thread = std::thread::spawn(move || {
            let ipc = Ipc::new(&node_name(&prefix, "test-state"), &prefix).unwrap();
            let mut p = ipc.publisher(&topics::STATE).unwrap();
            let period = Duration::from_secs_f64(1.0 / 120.0);
            let mut next = Instant::now();
            while !s.load(Ordering::Relaxed) {
                let mut m = UamState::default();
                m.header.stamp_ns = mono_ns();
                m.body_position_w_m = [1.0, 2.0, 3.0];
                p.publish(m).unwrap();
                next += period;
                std::thread::sleep(next.saturating_duration_since(Instant::now()));
            }
            p.sent()
        });
        StatePublisher {
            stop,
            thread: Some(thread),
        }
    }
}

impl std::ops::Drop for StatePublisher {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The bridge's vehicle-side sets for `vehicle`, listening on `endpoint`.
fn sets(cfg: &Path, vehicle: &str, endpoint: &str, extra: &[&str]) -> Vec<String> {
    let mut v = vec![
        format!("zenoh.vehicle={vehicle}"),
        format!("zenoh.listen=[\"{endpoint}\"]"),
        format!("zenoh.config_file=\"{}\"", cfg.display()),
        format!("zenoh.max_age_ms={MAX_AGE_MS:.1}"),
    ];
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

/// A timestamp `back` in the past on `s`'s clock.
fn old_stamp(s: &zenoh::Session, back: Duration) -> zenoh::time::Timestamp {
    let now = s.new_timestamp();
    let t = now.get_time().to_duration().saturating_sub(back);
    zenoh::time::Timestamp::new(t.into(), *now.get_id())
}

fn vehicle_name(tag: &str) -> String {
    unique_prefix(tag).replace('-', "_")
}

#[test]
fn state_and_health_reach_a_ground_session_over_loopback_and_bad_samples_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config_file(dir.path());
    let prefix = unique_prefix("zb-loop");
    let vehicle = vehicle_name("v");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let _bridge = start_bridge(
        Command::new(bridge_exe()),
        &prefix,
        &sets(&cfg, &vehicle, &endpoint, &[]),
    );
    let _pub = StatePublisher::start(&prefix);
    let s = wait_for(Duration::from_secs(10), || {
        let s = ground_session(&cfg, &endpoint);
        session::wait_linked(&s, Duration::from_secs(1)).then_some(s)
    })
    .expect("the ground session never linked to the bridge");
    let mut ground = Ground::new(
        s.clone(),
        &key::vehicle_expr(&vehicle),
        Freshness::new(MAX_AGE_MS, 100.0),
    )
    .unwrap();
    let start = Instant::now();
    let (mut states, mut health): (Vec<(Arrival, UamState)>, Option<Health>) = (Vec::new(), None);
    while start.elapsed() < Duration::from_secs(4) && (states.len() < 240 || health.is_none()) {
        let Some(a) = ground.recv(Duration::from_millis(200)) else {
            continue;
        };
        assert_eq!(a.vehicle, vehicle);
        match a.topic.as_str() {
            "state" => {
                let m: UamState = a.decode().unwrap();
                states.push((a, m));
            }
            "health/zenoh-bridge" => health = Some(a.decode().unwrap()),
            _ => {}
        }
    }
    assert!(
        states.len() >= 240,
        "{} states in 4 s at 120 Hz",
        states.len()
    );
    for w in states.windows(2) {
        assert!(w[1].1.header.seq > w[0].1.header.seq, "out of order");
    }
    for (a, m) in &states {
        assert_eq!(m.body_position_w_m, [1.0, 2.0, 3.0]);
        let mono_age = mono_ns().saturating_sub(m.header.stamp_ns);
        assert!(a.age_ns <= (MAX_AGE_MS * 1e6) as u64 && mono_age < 5_000_000_000);
    }
    let h = health.expect("no health/zenoh-bridge from the bridge");
    assert_eq!(h.node_id, NodeId::ZenohBridge as u64);
    let c = counters::ZenohBridge::from_slots(h.counters);
    assert!(c.linked >= 1, "{c:?}");
    assert!(c.sent > 0, "{c:?}");

    // A sender of another layout, a stale sample and a good one, on a
    // vehicle of their own: only the good one is handed out.
    let other = vehicle_name("fake");
    let mut g2 = Ground::new(
        s.clone(),
        &key::vehicle_expr(&other),
        Freshness::new(MAX_AGE_MS, 100.0),
    )
    .unwrap();
    let ke = key::key_expr(&other, "state");
    let p = s.declare_publisher(ke).wait().unwrap();
    let mut m = UamState::default();
    m.header.seq = 42;
    let bytes = wire::encode(&m);
    p.put(bytes.clone())
        .attachment(b"uam-layout/1 uam::UamState 3 624".to_vec())
        .timestamp(s.new_timestamp())
        .wait()
        .unwrap();
    p.put(bytes.clone())
        .attachment(wire::attachment_of::<UamState>())
        .timestamp(old_stamp(&s, Duration::from_secs(2)))
        .wait()
        .unwrap();
    p.put(bytes)
        .attachment(wire::attachment_of::<UamState>())
        .timestamp(s.new_timestamp())
        .wait()
        .unwrap();
    let a = g2.recv(Duration::from_secs(5)).expect("the good sample");
    assert_eq!(a.decode::<UamState>().unwrap().header.seq, 42);
    let name = format!("{other}/state");
    assert_eq!(g2.stats.drops_for(Drop::Layout), 1, "{:?}", g2.stats);
    assert_eq!(g2.stats.drops_for(Drop::Stale), 1, "{:?}", g2.stats);
    assert_eq!(g2.stats.topics[&name].delivered, 1);
    assert!(
        g2.stats
            .last_error
            .as_deref()
            .unwrap_or("")
            .contains("unknown layout of uam::UamState"),
        "{:?}",
        g2.stats.last_error
    );
}

#[test]
fn inbound_topics_come_in_read_only_under_remote_and_stale_or_unknown_ones_are_dropped() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config_file(dir.path());
    let prefix = unique_prefix("zb-in");
    let vehicle = vehicle_name("v");
    let other = vehicle_name("o");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let sub = format!("zenoh.subscribe=[\"{other}/state\"]");
    let _bridge = start_bridge(
        Command::new(bridge_exe()),
        &prefix,
        &sets(&cfg, &vehicle, &endpoint, &[&sub]),
    );
    let ipc = Ipc::new(&node_name(&prefix, "test-remote"), &prefix).unwrap();
    let remote = ipc
        .subscriber(&Topic::<UamState>::owned(key::remote_topic(
            &other, "state",
        )))
        .unwrap();
    let health = ipc.subscriber(&topics::health("zenoh-bridge")).unwrap();
    let s = wait_for(Duration::from_secs(10), || {
        let s = ground_session(&cfg, &endpoint);
        session::wait_linked(&s, Duration::from_secs(1)).then_some(s)
    })
    .expect("never linked to the bridge");
    let p = s
        .declare_publisher(key::key_expr(&other, "state"))
        .wait()
        .unwrap();
    // The sample's number goes in a field: the local publisher numbers
    // `header.seq` itself.
    let put = |n: u64, att: Vec<u8>, ts: zenoh::time::Timestamp| {
        let mut m = UamState::default();
        m.body_position_w_m[0] = n as f64;
        m.header.stamp_ns = 123; // the other machine's clock
        p.put(wire::encode(&m))
            .attachment(att)
            .timestamp(ts)
            .wait()
            .unwrap();
    };
    // The subscription reaches the sender a little after the link.
    let got = wait_for(Duration::from_secs(10), || {
        put(1, wire::attachment_of::<UamState>(), s.new_timestamp());
        std::thread::sleep(Duration::from_millis(50));
        remote.receive()
    })
    .expect("nothing republished on remote/<other>/state");
    let local_age = mono_ns().saturating_sub(got.msg.header.stamp_ns);
    assert!(
        local_age < 1_000_000_000,
        "restamped to the local clock: {local_age} ns"
    );
    let last = got.msg.header.trace.hops[got.msg.header.trace.hop_count as usize - 1];
    assert_eq!(last.node_id, NodeId::ZenohBridge as u64);
    put(
        2,
        b"uam-layout/1 uam::UamState 9 624".to_vec(),
        s.new_timestamp(),
    );
    put(
        3,
        wire::attachment_of::<UamState>(),
        old_stamp(&s, Duration::from_secs(3)),
    );
    put(4, wire::attachment_of::<UamState>(), s.new_timestamp());
    // Late copies of the first sample (sent until one arrived) are skipped.
    let r = wait_for(Duration::from_secs(5), || {
        remote
            .receive()
            .filter(|r| r.msg.body_position_w_m[0] != 1.0)
    })
    .unwrap_or_else(|| {
        let h = health.latest().map(|h| h.msg.detail.as_str().to_string());
        panic!("sample 4 never came; the bridge: {h:?}")
    });
    assert_eq!(
        r.msg.body_position_w_m[0], 4.0,
        "the bad-layout and the stale one were dropped"
    );
    let c = wait_for(Duration::from_secs(5), || {
        let h = health.latest()?;
        let c = counters::ZenohBridge::from_slots(h.msg.counters);
        (c.bad_layout >= 1 && c.stale >= 1).then_some((c, h.msg))
    });
    let (c, h) = c.expect("the bridge's health never counted the drops");
    assert!(c.received >= 2, "{c:?}");
    assert!(
        h.detail.as_str().contains("unknown layout"),
        "{}",
        h.detail.as_str()
    );
    // The stack's own state topic got nothing from outside.
    let own = ipc.subscriber(&topics::STATE).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    assert!(own.receive().is_none());
}

#[test]
fn a_3_s_link_cut_across_a_veth_pair_delivers_nothing_stale_and_the_stream_resumes() {
    let ns = match VethNs::new("zb") {
        Ok(ns) => ns,
        Err(e) => {
            eprintln!("skipped: {e}");
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let cfg = config_file(dir.path());
    let prefix = unique_prefix("zb-veth");
    let vehicle = vehicle_name("v");
    let endpoint = format!("tcp/{}:7447", ns.inner_addr);
    let _bridge = start_bridge(
        ns.command(bridge_exe()),
        &prefix,
        &sets(&cfg, &vehicle, &endpoint, &["zenoh.publish=[\"state\"]"]),
    );
    let _pub = StatePublisher::start(&prefix);
    let s = wait_for(Duration::from_secs(10), || {
        let s = ground_session(&cfg, &endpoint);
        session::wait_linked(&s, Duration::from_secs(1)).then_some(s)
    })
    .expect("never linked to the bridge across the veth pair");
    let mut ground = Ground::new(
        s,
        &key::key_expr(&vehicle, "state"),
        Freshness::new(MAX_AGE_MS, 100.0),
    )
    .unwrap();
    // (arrival time, age by the shared monotonic clock)
    let mut seen: Vec<(Instant, u64)> = Vec::new();
    let read_for = |d: Duration, seen: &mut Vec<(Instant, u64)>, g: &mut Ground| {
        let end = Instant::now() + d;
        while Instant::now() < end {
            if let Some(a) = g.recv(end.saturating_duration_since(Instant::now())) {
                let m: UamState = a.decode().unwrap();
                seen.push((Instant::now(), mono_ns().saturating_sub(m.header.stamp_ns)));
            }
        }
    };
    read_for(Duration::from_secs(2), &mut seen, &mut ground);
    let before = seen.len();
    assert!(before >= 120, "{before} states in 2 s before the cut");
    ns.set_link(false).unwrap();
    let down = Instant::now();
    read_for(Duration::from_secs(3), &mut seen, &mut ground);
    ns.set_link(true).unwrap();
    let up = Instant::now();
    read_for(Duration::from_secs(4), &mut seen, &mut ground);
    let max_age_ns = (MAX_AGE_MS * 1e6) as u64;
    for (t, age) in &seen {
        assert!(
            *age <= max_age_ns,
            "a state {age} ns old was delivered at {:?}",
            t.duration_since(down)
        );
    }
    let resumed = seen
        .iter()
        .find(|(t, _)| *t >= up)
        .map(|(t, _)| t.duration_since(up))
        .expect("the stream never came back after link-up");
    assert!(
        resumed <= Duration::from_secs(2),
        "resumed {resumed:?} after link-up"
    );
    let after = seen
        .iter()
        .filter(|(t, _)| *t >= up + Duration::from_secs(2))
        .count();
    assert!(after >= 120, "{after} states in the 2 s after recovery");
    eprintln!(
        "veth cut: {} before, resumed {:?} after link-up, {} stale dropped",
        before,
        resumed,
        ground.stats.drops_for(Drop::Stale)
    );
}
