//! Setpoint latency at 100 Hz over loopback UDP: from a reference handed to
//! the core to (a) the core's action, (b) the UDP send returning (what a
//! HopTrace records as the bridge's processing time), (c) the datagram's
//! arrival at the receiving socket. Prints a table of p50/p99/max.
//!
//! `cargo bench -p uam-mavlink-bridge --bench setpoint_latency [-- N]` (N samples, default 1000).

use std::sync::mpsc;
use std::time::{Duration, Instant};

use uam_mavlink_bridge::{Action, Bridge, BridgeConfig, Reference};
use uam_mavlink_link::messages::COMPONENT_ONBOARD_COMPUTER;
use uam_mavlink_link::{LinkConfig, MavLink, MavMessage, VelocitySetpoint};

fn percentile(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn row(name: &str, mut v: Vec<u64>) {
    v.sort_unstable();
    println!(
        "| {name:<28} | {:>5} | {:>8.1} | {:>8.1} | {:>8.1} |",
        v.len(),
        percentile(&v, 0.5) as f64 / 1e3,
        percentile(&v, 0.99) as f64 / 1e3,
        v.last().copied().unwrap_or(0) as f64 / 1e3
    );
}

fn main() {
    let n: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(1_000);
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
