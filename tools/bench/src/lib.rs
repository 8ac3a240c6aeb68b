//! `uam bench latency|scaling|chain|planner|all [--quick] [--csv DIR]`: the
//! latency and scaling benchmark suite, in one run on one machine.
//!
//! Latency (one hop, `CLOCK_MONOTONIC` send → receive across two processes;
//! this process sends, `uam bench peer` children receive, blocked until
//! woken; messages paced at a fixed interval, no back-to-back bursts):
//! - `hop`: `uam-runtime` (`Publisher::publish` of a `UamState`, 624 B,
//!   received in `Runtime::spin`) next to raw iceoryx2 of the same type with
//!   the same event wake-up;
//! - `payload`: raw iceoryx2 (`[u8]` slice + event), UDP loopback, Unix
//!   datagram and Unix stream sockets at 64 B … 1 MiB;
//! - `fanout`: `uam-runtime` with 1, 2, 4 and 8 subscriber processes (all
//!   receivers pooled, and per message the slowest receiver).
//!
//! Scaling ([`scaling`]): HQP solve time against arm DOF (4, 7, 12 joints of
//! a synthetic DH arm with the three tasks) and number of levels (1–6).
//!
//! Chain ([`chain`]): the full chain mocap → estimator → planner → drivers
//! under the SITL load, per hop and end to end, from a `uam sitl` run; then
//! the same scenario at mocap rates 120, 250, 500 and 1000 Hz, with
//! `runtime.spin_us` 50 and 200 at 120 Hz, and with the control path on
//! CPU 1 (`runtime.cpus`) and under `SCHED_FIFO` (`runtime.rt_priority`,
//! as root): latency to the servo bus and to the MAVLink wire, the
//! planner's processing, and each process's CPU.
//!
//! Planner ([`planner`]): the planner's cycle stage by stage (receive,
//! decode, model, task assembly, solve, checks, publish), paced at 120 Hz
//! and back to back.
//!
//! Prints tables (µs) and, with `--csv DIR`, writes `DIR/latency.csv`,
//! `DIR/scaling.csv`, `DIR/chain.csv`, `DIR/chain-sweep.csv` and
//! `DIR/planner.csv`. Run it from a release build.

pub mod chain;
pub mod planner;
pub mod scaling;
pub mod wire;
#[cfg(feature = "zenoh")]
pub mod zenoh;

use anyhow::{Context, Result, bail};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use uam_stats::Summary;
use wire::{Kind, STOP, Sender};

/// Options shared by the benchmarks.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchOpts {
    /// A short run (under a minute): fewer samples and payloads.
    #[arg(long)]
    pub quick: bool,
    /// Write CSV files into this folder.
    #[arg(long, value_name = "DIR")]
    pub csv: Option<PathBuf>,
}

/// Arguments of the receiving side (internal).
#[derive(clap::Args, Debug, Clone)]
pub struct PeerArgs {
    /// Transport.
    #[arg(long, value_enum)]
    pub kind: Kind,
    /// Address: IPC prefix or service name, or socket path ("-" for UDP).
    #[arg(long)]
    pub addr: String,
    /// Message size, bytes.
    #[arg(long)]
    pub size: usize,
}

/// Benchmark commands.
#[derive(clap::Subcommand, Debug)]
pub enum BenchCommand {
    /// One-hop latency: uam-runtime vs raw iceoryx2, sockets, payloads, fan-out.
    Latency(BenchOpts),
    /// HQP solve time against arm DOF and number of levels.
    Scaling(BenchOpts),
    /// The full chain mocap → estimator → planner → drivers under the SITL load.
    Chain(BenchOpts),
    /// The planner's cycle stage by stage: decode, model, tasks, solve, checks, publish.
    Planner(BenchOpts),
    /// All four.
    All(BenchOpts),
    /// The Zenoh bridge: state's hop over loopback and veth, and 1–8 vehicles into one ground.
    #[cfg(feature = "zenoh")]
    Zenoh(BenchOpts),
    /// The receiving side of a latency measurement.
    #[command(hide = true)]
    Peer(PeerArgs),
}

/// One row of the latency table.
#[derive(Debug, Clone)]
pub struct LatencyRow {
    /// Which sweep (`hop`, `payload`, `fanout`, `fanout-slowest`).
    pub test: &'static str,
    /// Transport name.
    pub transport: &'static str,
    /// Payload bytes.
    pub payload: usize,
    /// Receiving processes.
    pub subscribers: usize,
    /// Messages sent (after warm-up).
    pub sent: usize,
    /// Messages not received.
    pub lost: usize,
    /// One-hop latency, µs.
    pub us: Summary,
}

struct Peer {
    child: Child,
    out: BufReader<std::process::ChildStdout>,
    addr: String,
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn spawn_peer(kind: Kind, addr: &str, size: usize) -> Result<Peer> {
    let exe = std::env::current_exe().context("own executable")?;
    let mut child = Command::new(exe)
        .args(["bench", "peer", "--kind"])
        .arg(kind_arg(kind))
        .args(["--addr", addr, "--size", &size.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .context("spawn bench peer")?;
    let stdout = child.stdout.take().context("peer stdout")?;
    let mut out = BufReader::new(stdout);
    let mut line = String::new();
    out.read_line(&mut line)?;
    let Some(addr) = line.trim().strip_prefix("ready ") else {
        bail!("bench peer did not start: `{}`", line.trim());
    };
    Ok(Peer {
        addr: addr.to_string(),
        child,
        out,
    })
}

fn kind_arg(kind: Kind) -> &'static str {
    match kind {
        Kind::Runtime => "runtime",
        Kind::IoxMsg => "iox-msg",
        Kind::IoxSlice => "iox-slice",
        Kind::Udp => "udp",
        Kind::UdsDgram => "uds-dgram",
        Kind::UdsStream => "uds-stream",
    }
}

/// Runs the receiving side: prints `ready ADDR`, receives, prints the
/// `[index, latency_ns]` pairs as one JSON line.
pub fn peer(a: PeerArgs) -> Result<()> {
    let mut stdout = std::io::stdout();
    let mut ready = |addr: &str| {
        let _ = writeln!(stdout, "ready {addr}");
        let _ = stdout.flush();
    };
    let got = wire::receive(a.kind, &a.addr, a.size, Duration::from_secs(3), &mut ready)?;
    println!("{}", serde_json::to_string(&got)?);
    Ok(())
}

/// Pacing and counts of one measurement.
#[derive(Debug, Clone, Copy)]
pub struct Plan {
    /// Messages measured.
    pub samples: usize,
    /// Messages sent first and not measured.
    pub warmup: usize,
    /// Time between sends.
    pub interval: Duration,
}

impl Plan {
    /// `budget` of sending time per measurement, paced by payload size.
    pub fn for_size(size: usize, budget: Duration) -> Self {
        let interval = Duration::from_micros(match size {
            0..=65_536 => 1_000,
            65_537..=262_144 => 2_000,
            _ => 5_000,
        });
        let samples = ((budget.as_secs_f64() / interval.as_secs_f64()) as usize).max(100);
        Plan {
            samples,
            warmup: (samples / 10).clamp(20, 200),
            interval,
        }
    }
}

/// Measures one hop over `kind` at `size` bytes with `subs` receivers.
/// Returns the pooled latencies and, per message, the slowest receiver's.
pub fn measure(
    kind: Kind,
    size: usize,
    subs: usize,
    plan: Plan,
) -> Result<(Summary, Summary, usize)> {
    let id = format!("b{}x{}", std::process::id(), uam_stats::unique());
    let tmp = std::env::temp_dir();
    let mut peers = Vec::new();
    for i in 0..subs {
        let addr = match kind {
            Kind::Runtime => id.clone(),
            Kind::IoxMsg | Kind::IoxSlice => format!("{id}/bench/raw"),
            Kind::Udp => "-".to_string(),
            Kind::UdsDgram | Kind::UdsStream => {
                tmp.join(format!("uam-{id}-{i}.sock")).display().to_string()
            }
        };
        peers.push(spawn_peer(kind, &addr, size)?);
    }
    let mut senders = Vec::new();
    match kind {
        Kind::Runtime | Kind::IoxMsg | Kind::IoxSlice => {
            senders.push(Sender::connect(kind, &peers[0].addr, size)?);
        }
        _ => {
            for p in &peers {
                senders.push(Sender::connect(kind, &p.addr, size)?);
            }
        }
    }
    let mut buf = vec![0xA5u8; size.max(64)];
    let total = plan.warmup + plan.samples;
    let t0 = Instant::now();
    for i in 0..total {
        for s in senders.iter_mut() {
            s.send(i as u64, &mut buf)?;
        }
        let next = t0 + plan.interval * (i as u32 + 1);
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    for _ in 0..3 {
        for s in senders.iter_mut() {
            let _ = s.send(STOP, &mut buf);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    drop(senders);
    let mut pooled = Vec::new();
    let mut slowest = vec![None::<f64>; total];
    let mut lost = 0;
    for mut p in peers {
        let mut line = String::new();
        p.out.read_line(&mut line)?;
        let got: Vec<(u64, u64)> = serde_json::from_str(line.trim())
            .with_context(|| format!("peer result `{}`", line.trim()))?;
        let mut seen = 0;
        for (idx, ns) in got {
            let idx = idx as usize;
            if idx < plan.warmup || idx >= total {
                continue;
            }
            seen += 1;
            let us = ns as f64 * 1e-3;
            pooled.push(us);
            let s = &mut slowest[idx];
            *s = Some(s.map_or(us, |x: f64| x.max(us)));
        }
        lost += plan.samples.saturating_sub(seen);
    }
    let mut slow: Vec<f64> = slowest.into_iter().flatten().collect();
    Ok((Summary::of(&mut pooled), Summary::of(&mut slow), lost))
}

/// The latency sweeps.
pub fn latency(quick: bool) -> Result<Vec<LatencyRow>> {
    let budget = Duration::from_millis(if quick { 500 } else { 5_000 });
    let mut rows = Vec::new();
    let msg = std::mem::size_of::<uam_msgs::UamState>();
    let mut push = |test, kind: Kind, payload, subs, plan: Plan| -> Result<()> {
        let (all, slow, lost) = measure(kind, payload, subs, plan)?;
        rows.push(LatencyRow {
            test,
            transport: kind.name(),
            payload,
            subscribers: subs,
            sent: plan.samples,
            lost,
            us: all,
        });
        if subs > 1 {
            rows.push(LatencyRow {
                test: "fanout-slowest",
                transport: kind.name(),
                payload,
                subscribers: subs,
                sent: plan.samples,
                lost,
                us: slow,
            });
        }
        eprint!(".");
        Ok(())
    };
    // The runtime and raw iceoryx2 alternate in rounds, so that a load
    // change on the machine hits both alike.
    let rounds = if quick { 1 } else { 2 };
    let hop_plan = Plan::for_size(msg, budget / rounds);
    for _ in 0..rounds {
        push("hop", Kind::Runtime, msg, 1, hop_plan)?;
        push("hop", Kind::IoxMsg, msg, 1, hop_plan)?;
    }
    let sizes: &[usize] = if quick {
        &[64, 4096, 65_536, 1 << 20]
    } else {
        &[64, 256, 1024, 4096, 16_384, 65_536, 262_144, 1 << 20]
    };
    for &size in sizes {
        let plan = Plan::for_size(size, budget);
        for kind in [Kind::IoxSlice, Kind::Udp, Kind::UdsDgram, Kind::UdsStream] {
            push("payload", kind, size, 1, plan)?;
        }
    }
    for subs in [1, 2, 4, 8] {
        push(
            "fanout",
            Kind::Runtime,
            msg,
            subs,
            Plan::for_size(msg, budget),
        )?;
    }
    eprintln!();
    Ok(merge_rounds(rows))
}

/// Joins the rounds of the same measurement into one row (the summaries of
/// the rounds are combined conservatively: the larger p99 and max, the mean p50).
fn merge_rounds(rows: Vec<LatencyRow>) -> Vec<LatencyRow> {
    let mut out: Vec<LatencyRow> = Vec::new();
    for r in rows {
        if let Some(o) = out.iter_mut().find(|o| {
            o.test == r.test
                && o.transport == r.transport
                && o.payload == r.payload
                && o.subscribers == r.subscribers
        }) {
            let n = (o.us.count + r.us.count).max(1) as f64;
            o.us.p50 = (o.us.p50 * o.us.count as f64 + r.us.p50 * r.us.count as f64) / n;
            o.us.p99 = o.us.p99.max(r.us.p99);
            o.us.max = o.us.max.max(r.us.max);
            o.us.count += r.us.count;
            o.sent += r.sent;
            o.lost += r.lost;
        } else {
            out.push(r);
        }
    }
    out
}

/// The latency table.
pub fn latency_table(rows: &[LatencyRow]) -> String {
    let mut o = format!(
        "{:<15} {:<15} {:>9} {:>5} {:>7} {:>5} {:>9} {:>9} {:>10}\n",
        "test", "transport", "payload_B", "subs", "samples", "lost", "p50_us", "p99_us", "max_us"
    );
    for r in rows {
        o += &format!(
            "{:<15} {:<15} {:>9} {:>5} {:>7} {:>5} {:>9.1} {:>9.1} {:>10.1}\n",
            r.test,
            r.transport,
            r.payload,
            r.subscribers,
            r.us.count,
            r.lost,
            r.us.p50,
            r.us.p99,
            r.us.max
        );
    }
    o
}

fn latency_csv(rows: &[LatencyRow]) -> String {
    let mut o = String::from(
        "test,transport,payload_bytes,subscribers,samples,lost,p50_us,p99_us,max_us\n",
    );
    for r in rows {
        o += &format!(
            "{},{},{},{},{},{},{:.3},{:.3},{:.3}\n",
            r.test,
            r.transport,
            r.payload,
            r.subscribers,
            r.us.count,
            r.lost,
            r.us.p50,
            r.us.p99,
            r.us.max
        );
    }
    o
}

fn write_csv(dir: &Path, name: &str, text: &str) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let p = dir.join(name);
    std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
    eprintln!("uam: wrote {}", p.display());
    Ok(())
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find_map(|l| l.strip_prefix("model name"))
                .map(|m| m.trim_start_matches([' ', '\t', ':']).to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let load = load.split_whitespace().next().unwrap_or("?").to_string();
    format!("{cpu}, {cores} cores, load {load}")
}

/// Runs a benchmark command.
pub fn run(c: BenchCommand) -> Result<()> {
    let (opts, lat, scal, chn, plan) = match c {
        BenchCommand::Peer(a) => return peer(a),
        BenchCommand::Latency(o) => (o, true, false, false, false),
        BenchCommand::Scaling(o) => (o, false, true, false, false),
        BenchCommand::Chain(o) => (o, false, false, true, false),
        BenchCommand::Planner(o) => (o, false, false, false, true),
        BenchCommand::All(o) => (o, true, true, true, true),
        #[cfg(feature = "zenoh")]
        BenchCommand::Zenoh(o) => {
            println!("machine: {}", machine());
            let rows = zenoh::run(o.quick)?;
            println!(
                "\nZenoh bridge: state (624 B) at 120 Hz per vehicle, shared memory → bridge → ground (µs)\n{}",
                zenoh::table(&rows)
            );
            if let Some(d) = &o.csv {
                write_csv(d, "zenoh.csv", &zenoh::csv(&rows))?;
            }
            return Ok(());
        }
    };
    let t0 = Instant::now();
    println!("machine: {}", machine());
    if lat {
        let rows = latency(opts.quick)?;
        println!(
            "\none-hop latency (send → receive, µs)\n{}",
            latency_table(&rows)
        );
        if let Some(d) = &opts.csv {
            write_csv(d, "latency.csv", &latency_csv(&rows))?;
        }
    }
    if scal {
        let rows = scaling::run(opts.quick)?;
        println!("\nHQP solve time (µs per solve)\n{}", scaling::table(&rows));
        if let Some(d) = &opts.csv {
            write_csv(d, "scaling.csv", &scaling::csv(&rows))?;
        }
    }
    if chn {
        println!("\nfull chain under the SITL load (µs; running the grasp scenario...)");
        let (rows, report) = chain::run(opts.quick)?;
        println!("{}", chain::table(&rows, &report));
        if let Some(d) = &opts.csv {
            write_csv(d, "chain.csv", &chain::csv(&rows))?;
        }
        println!(
            "\nlatency and CPU against the mocap rate, runtime.spin_us, runtime.rt_priority and runtime.cpus (the same scenario per run)"
        );
        let sweep = chain::sweep(opts.quick)?;
        println!("{}", chain::sweep_table(&sweep));
        if let Some(d) = &opts.csv {
            write_csv(d, "chain-sweep.csv", &chain::sweep_csv(&sweep))?;
        }
    }
    if plan {
        let rows = planner::run(opts.quick)?;
        println!(
            "\nplanner cycle by stage (µs; paced at {} Hz and back to back)\n{}",
            planner::PACED_HZ,
            planner::table(&rows)
        );
        if let Some(d) = &opts.csv {
            write_csv(d, "planner.csv", &planner::csv(&rows))?;
        }
    }
    println!("total {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}
