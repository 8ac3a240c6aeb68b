//! Setpoint latency at 100 Hz.
//!
//! 1. The core over loopback UDP, in one process: from a reference handed to
//!    the core to (a) the core's action, (b) the UDP send returning, (c) the
//!    datagram's arrival at the receiving socket.
//! 2. The real `uam-mavlink-bridge` binary against the emulated autopilot,
//!    references published on `plan/body_velocity` at 100 Hz by this process,
//!    latency read from the bridge's `trace/hops`: the bridge hop's receive →
//!    UDP send returned (processing), the reference's publish → bridge receive
//!    (IPC transport), and publish → wire.
//!
//! Prints tables of p50/p99/max.
//! `cargo bench -p uam-mavlink-bridge --bench setpoint_latency [-- N]` (N samples, default 1000;
//! `--profile dev` reuses the test build).

#[path = "../tests/common/mod.rs"]
mod common;

use std::sync::mpsc;
use std::time::{Duration, Instant};

use uam_mavlink_bridge::{Action, Bridge, BridgeConfig, Reference};
use uam_mavlink_link::messages::COMPONENT_ONBOARD_COMPUTER;
use uam_mavlink_link::{LinkConfig, MavLink, MavMessage, VelocitySetpoint};
use uam_stats::Summary;

/// A table row of latencies given in ns, shown in µs.
fn row(name: &str, v: Vec<u64>) {
    let mut us: Vec<f64> = v.iter().map(|&ns| ns as f64 / 1e3).collect();
    let s = Summary::of(&mut us);
    println!(
        "| {name:<28} | {:>5} | {:>8.1} | {:>8.1} | {:>8.1} |",
        s.count, s.p50, s.p99, s.max
    );
}

fn main() {
    let n: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(1_000);
    core_over_udp(n);
    println!();
    real_binary(n);
}

/// The real binary: references at 100 Hz in, HopTraces out.
fn real_binary(n: usize) {
    use uam_msgs::{BodyVelocityRef, NodeId, topics};
    use uam_runtime::{Ipc, mono_ns, trace};

    let prefix = common::unique_prefix("bench");
    let vehicle = common::Vehicle::start(Default::default());
    let mut bridge = common::spawn_bridge(
        env!("CARGO_BIN_EXE_uam-mavlink-bridge"),
        &prefix,
        vehicle.port(),
        &[],
    );
    let ipc = Ipc::new("bench", &prefix).expect("ipc");
    let mut refs = ipc
        .publisher(&topics::PLAN_BODY_VELOCITY)
        .expect("publisher");
    let hops = ipc.subscriber(&topics::TRACE_HOPS).expect("subscriber");
    let period = Duration::from_millis(10);
    let mut next = Instant::now();
    let (mut proc_ns, mut ipc_ns, mut e2e_ns) = (Vec::new(), Vec::new(), Vec::new());
    let mut sent = 0u64;
    let deadline = Instant::now() + Duration::from_secs(30) + period * n as u32;
    // Warm-up: the pilot's engagement (arm, OFFBOARD) before measuring.
    let mut engaged_at = None;
    while proc_ns.len() < n && Instant::now() < deadline {
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
        next += period;
        let t = mono_ns();
        let mut m = BodyVelocityRef {
            velocity_w_mps: [0.1, -0.1, 0.0],
            yaw_rate_radps: 0.05,
            ..Default::default()
        };
        m.header.stamp_ns = t;
        m.header.trace = trace::start(sent, NodeId::Planner, t, mono_ns());
        refs.publish(m).expect("publish");
        sent += 1;
        let c = vehicle.handle.command();
        if engaged_at.is_none() && c.armed && c.mode == uam_mavlink_link::Px4Mode::Offboard {
            engaged_at = Some(sent);
        }
        if engaged_at.is_none() && sent.is_multiple_of(20) {
            // The pilot arms and selects OFFBOARD.
            vehicle.pilot_engage();
        }
        while let Some(r) = hops.receive() {
            let Some(first) = engaged_at else { continue };
            if r.msg.ref_seq < first {
                continue;
            }
            let h = r.msg.header.trace.hops();
            if let [p, b] = h {
                proc_ns.push(b.send_ns.saturating_sub(b.recv_ns));
                ipc_ns.push(b.recv_ns.saturating_sub(p.send_ns));
                e2e_ns.push(r.msg.wire_ns.saturating_sub(p.send_ns));
            }
        }
    }
    let _ = bridge.terminate(Duration::from_secs(5));
    println!(
        "real uam-mavlink-bridge, references at 100 Hz on plan/body_velocity, from trace/hops (µs)"
    );
    println!("| stage                        |     n |      p50 |      p99 |      max |");
    println!("|------------------------------|-------|----------|----------|----------|");
    row("bridge recv → UDP send done", proc_ns);
    row("publish → bridge recv (IPC)", ipc_ns);
    row("publish → wire", e2e_ns);
    println!(
        "references sent {sent}, autopilot setpoints {}",
        vehicle.handle.status().stats.setpoints
    );
}

/// The core and a link in this process.
fn core_over_udp(n: usize) {
    let rx = MavLink::open(&LinkConfig::new("udpin:127.0.0.1:0", 1, 1)).expect("receiver");
    let port = rx.local_addr().expect("port").port();
    let tx = MavLink::open(&LinkConfig::new(
        format!("udpout:127.0.0.1:{port}"),
        1,
        COMPONENT_ONBOARD_COMPUTER,
    ))
    .expect("sender");
    let origin = Instant::now();
    let now = move || origin.elapsed().as_nanos() as u64;
    let (arrivals_tx, arrivals) = mpsc::channel();
    let receiver = std::thread::spawn(move || {
        let mut got = 0;
        while got < n {
            match rx.recv_timeout(Duration::from_secs(2)) {
                Ok(Some((_, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)))) => {
                    got += 1;
                    let _ = arrivals_tx.send(now());
                }
                Ok(Some(_)) => {}
                _ => break,
            }
        }
    });

    let mut bridge = Bridge::new(BridgeConfig::default()).expect("config");
    let (mut core, mut send, mut starts) = (Vec::new(), Vec::new(), Vec::new());
    let period = Duration::from_millis(10);
    let mut next = Instant::now();
    for i in 0..n {
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
        next += period;
        let t0 = now();
        let sp = VelocitySetpoint {
            velocity_enu_mps: [0.1 * (i % 7) as f64, -0.2, 0.05],
            yaw_rate_radps: 0.01,
        };
        bridge.on_reference(
            t0,
            Reference {
                stamp_ns: t0,
                setpoint: sp,
            },
        );
        let actions = bridge.poll(t0);
        let t1 = now();
        for a in &actions {
            tx.send(a.message()).expect("send");
            if matches!(a, Action::SendSetpoint { .. }) {
                send.push(now() - t0);
            }
        }
        core.push(t1 - t0);
        starts.push(t0);
    }
    let _ = receiver.join();
    let wire: Vec<u64> = arrivals
        .try_iter()
        .zip(&starts)
        .map(|(arrived, t0)| arrived.saturating_sub(*t0))
        .collect();
    println!("setpoint latency at 100 Hz, {n} references, loopback UDP (µs)");
    println!("| stage                        |     n |      p50 |      p99 |      max |");
    println!("|------------------------------|-------|----------|----------|----------|");
    row("reference → core action", core);
    row("reference → UDP send done", send);
    row("reference → receiver socket", wire);
    println!("link stats: {:?}", tx.stats());
}
