//! After warm-up, neither the protocol client's poll (VRPN over TCP, NatNet
//! over UDP, real localhost sockets against the simulated servers: reading
//! and parsing) nor the service's per-sample step (each sample stamped,
//! mapped into ENU and handed to the health, [`SampleOut::prepare`])
//! performs a heap allocation: the clients decode into buffers they keep.
//! The publish on the real IPC topics follows, not counted (iceoryx2 0.10
//! allocates in every loan). The server's side runs on another thread.

use std::sync::Arc;
use std::time::{Duration, Instant};

use uam_config::Airframe;
use uam_mocap::{LinkHealth, SampleOut, Settings};
use uam_mocap_proto::{BodySample, MocapClient};
use uam_mocap_server::ServedBody;
use uam_mocap_server::natnet::{NatNetServer, NatNetServerConfig};
use uam_mocap_server::vrpn::VrpnServer;
use uam_msgs::topics;
use uam_runtime::{Ipc, mono_ns};
use uam_test_support::{CountingAlloc, count_allocations, counter_works, unique_prefix};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

fn frame(k: u64) -> Vec<ServedBody> {
    let x = k as f64 * 1e-3;
    let h = (0.1 * x).sin() * 0.5;
    vec![
        ServedBody {
            name: "body".into(),
            position_m: [0.5 + x, -0.25, 1.0],
            quat_xyzw: [0.0, 0.0, h.sin(), h.cos()],
            tracked: true,
        },
        ServedBody {
            name: "target".into(),
            position_m: [2.0, x, 0.1],
            quat_xyzw: [0.0, 0.0, 0.0, 1.0],
            tracked: true,
        },
    ]
}

/// Feeds frames with `send` and runs the step on each poll (with
/// `count_poll`, the poll's allocations count too); returns the samples
/// published after the warm-up and the allocating frames.
fn run(
    name: &str,
    sets: &[String],
    count_poll: bool,
    mut send: impl FnMut(&[ServedBody]),
) -> (u64, Vec<(u64, u64)>) {
    assert!(counter_works(), "the counting allocator is not installed");
    let airframe = Airframe::paper_with(sets).expect("airframe");
    let settings = Settings::from_airframe(&airframe).expect("settings");
    let prefix = unique_prefix(name);
    let ipc = Ipc::new(&uam_runtime::node_name(&prefix, "mocap-rx"), &prefix).expect("ipc");
    let mut pubs = [
        ipc.publisher(&topics::MOCAP_BODY).expect("body topic"),
        ipc.publisher(&topics::MOCAP_TARGET).expect("target topic"),
    ];
    let body_sub = ipc.subscriber(&topics::MOCAP_BODY).expect("subscriber");
    let mut health = LinkHealth::new(settings.kind.name(), &settings.host);
    let mut out = SampleOut::new(&settings);
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut client: Box<dyn MocapClient> = loop {
        match settings.connect() {
            Ok(c) => break c,
            Err(e) if Instant::now() < deadline => {
                eprintln!("connect: {e}");
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => panic!("connect: {e}"),
        }
    };
    let mut buf: Vec<BodySample> = Vec::with_capacity(64);
    let mut msgs = Vec::with_capacity(64);
    let mut published = 0;
    let mut allocating = Vec::new();
    let mut seen = 0u64;
    let frames = 1_500u64;
    let warm_up = 300;
    for k in 0..frames {
        let f = frame(k);
        send(&f);
        buf.clear();
        let mono = mono_ns();
        let (result, n_poll) =
            count_allocations(|| client.poll(Duration::from_millis(20), &mut buf));
        let ((), n_step) = count_allocations(|| {
            for s in &buf {
                if let Some((msg, c)) = out.prepare(&mut health, s, Some(mono), mono, 1.0) {
                    msgs.push((s.body, msg, c));
                }
            }
        });
        let n = if count_poll { n_poll + n_step } else { n_step };
        result.expect("poll");
        // Not counted: iceoryx2 0.10 allocates in every loan (the sample's
        // shared state), which this crate cannot avoid.
        for (body, msg, c) in msgs.drain(..) {
            pubs[body].publish(msg).expect("publish");
            health.on_published(mono, body, c.tracked, c.degenerate);
        }
        while body_sub.receive().is_some() {
            seen += 1;
        }
        if k >= warm_up {
            published += buf.len() as u64;
            if n > 0 {
                allocating.push((k, n));
            }
        }
    }
    assert!(seen > 0, "no body pose reached the topic");
    (published, allocating)
}

fn sets(pairs: &[&str]) -> Vec<String> {
    pairs.iter().map(|s| format!("mocap.{s}")).collect()
}

fn vrpn(count_poll: bool) {
    let server = Arc::new(VrpnServer::bind(0, ["body", "target"]).expect("bind"));
    let port = server.port();
    let (published, allocating) = run(
        "alloc-vrpn",
        &sets(&[
            "kind=vrpn",
            "host=127.0.0.1",
            &format!("port={port}"),
            "body=body",
            "target=target",
        ]),
        count_poll,
        |f| {
            server.publish(f);
        },
    );
    assert!(published >= 1_000, "{published} samples after the warm-up");
    assert!(
        allocating.is_empty(),
        "{} polls allocated (frame, count): {:?}",
        allocating.len(),
        &allocating[..allocating.len().min(20)]
    );
}

fn natnet(count_poll: bool) {
    let server = Arc::new(
        NatNetServer::bind(NatNetServerConfig {
            command_port: 0,
            bodies: vec!["body".into(), "target".into()],
            system_latency: Duration::from_millis(5),
            ..NatNetServerConfig::default()
        })
        .expect("bind"),
    );
    let port = server.command_port();
    let (published, allocating) = run(
        "alloc-natnet",
        &sets(&[
            "kind=natnet",
            "host=127.0.0.1",
            &format!("command_port={port}"),
            "up_axis=y",
            "body=body",
            "target=target",
        ]),
        count_poll,
        |f| {
            let _ = server.publish(f);
        },
    );
    assert!(published >= 1_000, "{published} samples after the warm-up");
    assert!(
        allocating.is_empty(),
        "{} polls allocated (frame, count): {:?}",
        allocating.len(),
        &allocating[..allocating.len().min(20)]
    );
}

#[test]
fn vrpn_no_allocation_per_sample_step_after_warm_up() {
    vrpn(false);
}

#[test]
fn natnet_no_allocation_per_sample_step_after_warm_up() {
    natnet(false);
}

#[test]
fn vrpn_no_allocation_per_poll_after_warm_up() {
    vrpn(true);
}

#[test]
fn natnet_no_allocation_per_poll_after_warm_up() {
    natnet(true);
}
