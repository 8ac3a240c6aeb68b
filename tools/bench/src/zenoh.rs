//! `uam bench zenoh`: the Zenoh bridge's hop, and how its cost grows with
//! the number of vehicles.
//!
//! Each vehicle is a `uam-zenoh-bridge` process with an IPC prefix of its
//! own; this process publishes its `state` (UamState, 624 B) at 120 Hz into
//! that stack's shared memory, stamped with `CLOCK_MONOTONIC`, and receives
//! every vehicle's topics in one ground Zenoh session. Latency is the
//! ground's receive time minus the stamp (the machine shares one monotonic
//! clock, network namespaces included): shared memory → bridge → Zenoh →
//! ground. Over `veth` each bridge runs in a network namespace of its own
//! (root only), its traffic crossing a veth pair. Bridge CPU is from
//! `/proc/<pid>/stat` over the measurement; bytes/s are the payload and
//! attachment bytes the ground received (all topics, no protocol overhead).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use uam_config::Zenoh;
use uam_msgs::{UamState, topics};
use uam_runtime::{Ipc, mono_ns, node_name};
use uam_stats::Summary;
use uam_zenoh_bridge::ground::Ground;
use uam_zenoh_bridge::netns::VethNs;
use uam_zenoh_bridge::{Freshness, key, session};

/// One row of the Zenoh table.
#[derive(Debug, Clone)]
pub struct ZenohRow {
    /// `loopback` or `veth`.
    pub link: &'static str,
    /// Vehicles (bridges) publishing into the one ground session.
    pub vehicles: usize,
    /// States received, all vehicles.
    pub received: usize,
    /// States sent but not received.
    pub lost: usize,
    /// Latency shared memory → ground, µs (p50, p99, max).
    pub us: Summary,
    /// p99.9, µs.
    pub p999_us: f64,
    /// CPU of one bridge, % of a core (mean over the bridges).
    pub bridge_cpu_percent: f64,
    /// Bytes per second the ground received, all topics.
    pub bytes_per_s: f64,
}

struct Bridge {
    child: Child,
    _ns: Option<VethNs>,
}

impl Drop for Bridge {
    fn drop(&mut self) {
        let _ = nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(self.child.id() as i32),
            nix::sys::signal::Signal::SIGTERM,
        );
        let end = Instant::now() + Duration::from_secs(3);
        while Instant::now() < end {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn bridge_exe() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("own executable")?;
    let p = exe.with_file_name("uam-zenoh-bridge");
    if !p.is_file() {
        bail!(
            "{} not found: build it with `cargo build --release -p uam-zenoh-bridge --features zenoh`",
            p.display()
        );
    }
    Ok(p)
}

fn cpu_ticks(pid: u32) -> Option<u64> {
    uam_runtime::procinfo::sample(pid).map(|s| s.cpu_ticks)
}

fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

fn start_bridge(cfg: &Path, prefix: &str, vehicle: &str, veth: bool) -> Result<(Bridge, String)> {
    let exe = bridge_exe()?;
    let (ns, endpoint) = if veth {
        let ns = VethNs::new("bench")?;
        let ep = format!("tcp/{}:7447", ns.inner_addr);
        (Some(ns), ep)
    } else {
        (None, format!("tcp/127.0.0.1:{}", free_port()?))
    };
    let mut cmd = match &ns {
        Some(ns) => ns.command(&exe),
        None => Command::new(&exe),
    };
    cmd.arg("--ipc-prefix")
        .arg(prefix)
        .args(["--set", &format!("zenoh.vehicle={vehicle}")])
        .args(["--set", &format!("zenoh.listen=[\"{endpoint}\"]")])
        .args(["--set", &format!("zenoh.config_file=\"{}\"", cfg.display())])
        // Errors only: the bridges in other namespaces that gossip scouting
        // names but this one cannot reach are warned about, not measured.
        .env("RUST_LOG", "error")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    let child = cmd.spawn().context("spawn uam-zenoh-bridge")?;
    Ok((Bridge { child, _ns: ns }, endpoint))
}

/// Measures `vehicles` bridges into one ground over `veth` or loopback,
/// for `duration` after a warm-up.
pub fn measure(vehicles: usize, veth: bool, duration: Duration) -> Result<ZenohRow> {
    let dir = std::env::temp_dir().join(format!("uam-bench-zenoh-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let cfg = dir.join("zenoh.json5");
    std::fs::write(&cfg, "{ scouting: { multicast: { enabled: false } } }\n")?;
    let tag = format!("b{}x{}", std::process::id(), uam_stats::unique());
    let mut bridges = Vec::new();
    let mut endpoints = Vec::new();
    let mut prefixes = Vec::new();
    for i in 0..vehicles {
        let prefix = format!("{tag}-{i}");
        let (b, ep) = start_bridge(&cfg, &prefix, &format!("{tag}_{i}"), veth)?;
        bridges.push(b);
        endpoints.push(ep);
        prefixes.push(prefix);
    }
    let s = session::open(&Zenoh {
        connect: endpoints,
        config_file: cfg.display().to_string(),
        ..Zenoh::default()
    })?;
    let mut ground = Ground::new(s, &key::vehicle_expr("*"), Freshness::new(1000.0, 100.0))?;
    let stop = Arc::new(AtomicBool::new(false));
    let mut threads = Vec::new();
    for p in &prefixes {
        let (p, stop) = (p.clone(), stop.clone());
        threads.push(std::thread::spawn(move || -> u64 {
            let Ok(ipc) = Ipc::new(&node_name(&p, "bench-state"), &p) else {
                return 0;
            };
            let Ok(mut publ) = ipc.publisher(&topics::STATE) else {
                return 0;
            };
            let mut next = Instant::now();
            let mut measured = 0;
            while !stop.load(Ordering::Relaxed) {
                let mut m = UamState::default();
                m.header.stamp_ns = mono_ns();
                if publ.publish(m).is_ok() {
                    measured += 1;
                }
                next += Duration::from_secs_f64(1.0 / 120.0);
                std::thread::sleep(next.saturating_duration_since(Instant::now()));
            }
            measured
        }));
    }
    // Warm-up: until every vehicle's state arrives (links, subscriptions).
    let mut seen = std::collections::BTreeSet::new();
    let warm_end = Instant::now() + Duration::from_secs(20);
    while seen.len() < vehicles && Instant::now() < warm_end {
        if let Some(a) = ground.recv(Duration::from_millis(100))
            && a.topic == "state"
        {
            seen.insert(a.vehicle);
        }
    }
    if seen.len() < vehicles {
        stop.store(true, Ordering::Relaxed);
        bail!(
            "only {} of {vehicles} vehicles reached the ground",
            seen.len()
        );
    }
    std::thread::sleep(Duration::from_millis(500));
    while ground.recv(Duration::ZERO).is_some() {}
    let tck = uam_runtime::procinfo::clock_ticks_per_s();
    let cpu0: Vec<u64> = bridges
        .iter()
        .map(|b| cpu_ticks(b.child.id()).unwrap_or(0))
        .collect();
    let t0 = Instant::now();
    let mut lat = Vec::new();
    let mut bytes = 0usize;
    let mut states = 0usize;
    while t0.elapsed() < duration {
        if let Some(a) = ground.recv(Duration::from_millis(50)) {
            let now = mono_ns();
            bytes += a.payload.len() + a.attachment.as_ref().map_or(0, |x| x.len());
            if a.topic == "state"
                && let Ok(m) = a.decode::<UamState>()
            {
                lat.push(now.saturating_sub(m.header.stamp_ns) as f64 / 1e3);
                states += 1;
            }
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let cpu: f64 = bridges
        .iter()
        .zip(&cpu0)
        .map(|(b, c0)| {
            cpu_ticks(b.child.id()).unwrap_or(*c0).saturating_sub(*c0) as f64 / tck / wall * 100.0
        })
        .sum::<f64>()
        / vehicles as f64;
    stop.store(true, Ordering::Relaxed);
    for t in threads {
        let _ = t.join();
    }
    let expected = (wall * 120.0 * vehicles as f64) as usize;
    let p999 = uam_stats::quantile_of(lat.clone(), 0.999);
    let us = Summary::of(&mut lat);
    drop(ground);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(ZenohRow {
        link: if veth { "veth" } else { "loopback" },
        vehicles,
        received: states,
        lost: expected.saturating_sub(states),
        us,
        p999_us: p999,
        bridge_cpu_percent: cpu,
        bytes_per_s: bytes as f64 / wall,
    })
}

/// The whole sweep: 1 vehicle over loopback and over veth (root only),
/// then 1, 2, 4, 8 vehicles over loopback (and veth when root).
pub fn run(quick: bool) -> Result<Vec<ZenohRow>> {
    let d = Duration::from_secs(if quick { 5 } else { 20 });
    let veth = uam_zenoh_bridge::netns::available();
    if !veth {
        println!("(not root or no `ip netns`: loopback only)");
    }
    let counts: &[usize] = if quick { &[1, 2, 4] } else { &[1, 2, 4, 8] };
    let mut rows = Vec::new();
    for &n in counts {
        rows.push(measure(n, false, d)?);
        if veth {
            rows.push(measure(n, true, d)?);
        }
    }
    Ok(rows)
}

/// The rows as a table (µs).
pub fn table(rows: &[ZenohRow]) -> String {
    let mut o = format!(
        "{:<9} {:>8} {:>8} {:>6} {:>8} {:>8} {:>8} {:>8} {:>10} {:>10}\n",
        "link", "vehicles", "states", "lost", "p50", "p99", "p99.9", "max", "bridge CPU", "bytes/s"
    );
    for r in rows {
        o += &format!(
            "{:<9} {:>8} {:>8} {:>6} {:>8.0} {:>8.0} {:>8.0} {:>8.0} {:>9.1}% {:>10.0}\n",
            r.link,
            r.vehicles,
            r.received,
            r.lost,
            r.us.p50,
            r.us.p99,
            r.p999_us,
            r.us.max,
            r.bridge_cpu_percent,
            r.bytes_per_s
        );
    }
    o
}

/// The rows as CSV.
pub fn csv(rows: &[ZenohRow]) -> String {
    let mut o = String::from(
        "link,vehicles,states,lost,p50_us,p99_us,p999_us,max_us,bridge_cpu_percent,bytes_per_s\n",
    );
    for r in rows {
        o += &format!(
            "{},{},{},{},{:.1},{:.1},{:.1},{:.1},{:.2},{:.0}\n",
            r.link,
            r.vehicles,
            r.received,
            r.lost,
            r.us.p50,
            r.us.p99,
            r.p999_us,
            r.us.max,
            r.bridge_cpu_percent,
            r.bytes_per_s
        );
    }
    o
}
