//! `uam top [--ipc-prefix P] [--once] [--json] [--window S]`: live rates,
//! hop latencies and service health of a running stack.
//!
//! - Per topic (every fixed topic and `health/<service>`): the rate over
//!   the sliding window (sequence numbers per publisher over wall time, so
//!   it stays right when this monitor misses a sample), the number of
//!   publishers and of subscribers registered with the topic (this monitor
//!   not counted), the publishers heard from in the window, and the samples
//!   lost in the window (sequence gaps per publisher, as seen here).
//! - Per hop, from the `trace/hops` traces of the sinks: `<node>.transport`
//!   (receive minus the previous hop's send) and `<node>.processing` (send
//!   minus receive; for the first hop, send minus the sample time), p50 /
//!   p99 / max over the window in µs. Hops that two sinks share (estimator,
//!   planner) count once per trace. End to end: wire time minus sample time,
//!   over all sinks and per sink.
//! - Per service: the last health (state, detail, age) and, for the
//!   processes `uam-<service>` of this stack found in `/proc`, CPU % and RSS.
//!
//! `--zenoh ENDPOINT` (with the feature `zenoh`) shows every vehicle seen
//! over Zenoh instead: per vehicle its topics (rate, age at arrival by
//! Zenoh's HLC: the hop from the vehicle's bridge), its own hop latencies
//! (from its `trace/hops`), its services' health,
//! and what was dropped at arrival; no shared memory needed.
//!
//! `--once` samples for the window (default 2 s) and prints once; with
//! `--json` it prints one object:
//! `{"window_s", "topics": {"<name>": {"rate_hz", "publishers", "heard",
//! "subscribers", "lost"}}, "hops": {"<hop>": {"p50_us", "p99_us", "max_us",
//! "count"}}, "end_to_end": {"p50_us", "p99_us", "max_us", "count",
//! "by_sink": {"<sink>": {...}}}, "services": {"<name>": {"state", "detail",
//! "health_age_ms", "messages_in", "messages_out", "pids", "cpu_percent",
//! "rss_kib"}}}`. Without `--once` a plain table refreshes every second.

use anyhow::{Result, anyhow};
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use serde_json::{Value, json};
use std::collections::{BTreeMap, HashMap};
use std::time::Duration;
use uam_msgs::{Health, HopTrace, ServiceState, topics};
use uam_runtime::{Ipc, mono_ns};

use crate::live::tap::{self, Tap};
use uam_runtime::procinfo;

mod stats;
pub use stats::{HopStats, TopicStat};

/// Arguments of `uam top`.
#[derive(clap::Args, Debug)]
pub struct TopArgs {
    /// IPC prefix of the stack.
    #[arg(long, value_name = "P", env = "UAM_IPC_PREFIX", default_value = "")]
    pub ipc_prefix: String,
    /// Sample for one window, print once and exit.
    #[arg(long)]
    pub once: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Sliding window, seconds.
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    pub window: f64,
    /// Every vehicle seen over Zenoh instead of this machine's stack.
    #[cfg(feature = "zenoh")]
    #[command(flatten)]
    pub ground: crate::live::zenoh::GroundArgs,
}

/// What `uam top` knows about one service.
#[derive(Debug, Clone, Default)]
struct ServiceStat {
    health: Option<(Health, u64)>,
    pids: Vec<u32>,
    cpu_percent: Option<f64>,
    rss_kib: Option<u64>,
}

/// The monitor: taps on every topic and the statistics built from them.
pub struct Monitor {
    prefix: String,
    window_ns: u64,
    ipc: Ipc,
    taps: Vec<Box<dyn Tap>>,
    topics: BTreeMap<String, TopicStat>,
    hops: HopStats,
    services: BTreeMap<String, ServiceStat>,
    cpu_prev: HashMap<u32, (u64, u64)>,
    tck: f64,
}

impl Monitor {
    /// Opens taps on every topic of the stack with IPC prefix `prefix`.
    pub fn new(prefix: &str, window_s: f64) -> Result<Self> {
        let ipc = tap::tool_node("top", prefix)?;
        let mut m = Monitor {
            prefix: prefix.to_string(),
            window_ns: (window_s.max(0.1) * 1e9) as u64,
            ipc,
            taps: Vec::new(),
            topics: BTreeMap::new(),
            hops: HopStats::default(),
            services: BTreeMap::new(),
            cpu_prev: HashMap::new(),
            tck: procinfo::clock_ticks_per_s(),
        };
        for t in tap::fixed_topics() {
            // A topic that cannot be opened (iceoryx2 refuses it) is skipped, not fatal.
            if let Err(e) = m.add_tap(t) {
                eprintln!("uam: skipping {t}: {e:#}");
            }
        }
        m.discover()?;
        m.discard_history();
        Ok(m)
    }

    /// Drops the samples the taps hold from before they were opened (a
    /// service's history, delivered in one burst on the first receive):
    /// counted, they would inflate the rates of the first window. The
    /// services' last health is kept.
    fn discard_history(&mut self) {
        let mut topics = self.topics.clone();
        let mut hops = HopStats::default();
        drain(&self.taps, &mut topics, &mut hops, &mut self.services);
    }

    fn add_tap(&mut self, name: &str) -> Result<()> {
        if self.topics.contains_key(name) {
            return Ok(());
        }
        self.taps.push(tap::open(&self.ipc, name)?);
        self.topics.insert(name.to_string(), TopicStat::default());
        Ok(())
    }

    /// Adds taps for services that appeared since the last look.
    pub fn discover(&mut self) -> Result<()> {
        let mut names: Vec<String> = topics::SERVICES.iter().map(|s| s.to_string()).collect();
        names.extend(tap::discover_health(&self.ipc));
        for s in names {
            self.add_tap(&format!("health/{s}"))?;
            self.services.entry(s).or_default();
        }
        Ok(())
    }

    /// Receives until `deadline_ns` (monotonic); false on SIGINT/SIGTERM.
    pub fn pump_until(&mut self, deadline_ns: u64) -> Result<bool> {
        let ws = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| anyhow!("create waitset: {e:?}"))?;
        let mut guards = Vec::with_capacity(self.taps.len());
        for t in &self.taps {
            guards.push(
                ws.attach_notification(t.listener())
                    .map_err(|e| anyhow!("attach listener: {e:?}"))?,
            );
        }
        // Topics published without a wake-up (sim/clock) are collected at 100 Hz.
        let _poll = ws
            .attach_interval(Duration::from_millis(10))
            .map_err(|e| anyhow!("attach interval: {e:?}"))?;
        loop {
            let now = mono_ns();
            if now >= deadline_ns {
                return Ok(true);
            }
            let r = ws.wait_and_process_once_with_timeout(
                |_| CallbackProgression::Continue,
                Duration::from_nanos(deadline_ns - now),
            );
            match r {
                Ok(WaitSetRunResult::TerminationRequest) => {
                    return Ok(false);
                }
                Ok(_) => {}
                Err(e) => return Err(anyhow!("wait: {e:?}")),
            }
            drain(
                &self.taps,
                &mut self.topics,
                &mut self.hops,
                &mut self.services,
            );
        }
    }

    /// Updates connection counts, prunes the window and samples `/proc`.
    pub fn refresh(&mut self) {
        let now = mono_ns();
        let cutoff = now.saturating_sub(self.window_ns);
        for t in &self.taps {
            if let Some(s) = self.topics.get_mut(t.topic()) {
                s.publishers = t.publishers();
                s.subscribers = t.subscribers();
                s.prune(cutoff);
            }
        }
        self.hops.prune(cutoff);
        for (name, s) in self.services.iter_mut() {
            s.pids = procinfo::find_pids(name, &self.prefix);
            s.cpu_percent = None;
            s.rss_kib = None;
            for pid in &s.pids {
                let Some(p) = procinfo::sample(*pid) else {
                    continue;
                };
                *s.rss_kib.get_or_insert(0) += p.rss_kib;
                if let Some((ticks, t)) = self.cpu_prev.insert(*pid, (p.cpu_ticks, now))
                    && now > t
                {
                    let cpu = (p.cpu_ticks.saturating_sub(ticks) as f64 / self.tck)
                        / ((now - t) as f64 * 1e-9)
                        * 100.0;
                    *s.cpu_percent.get_or_insert(0.0) += cpu;
                }
            }
        }
    }

    /// The JSON report (see the module doc).
    pub fn json(&self) -> Value {
        let w = self.window_ns as f64 * 1e-9;
        let topics: serde_json::Map<String, Value> = self
            .topics
            .iter()
            .map(|(k, s)| {
                (
                    k.clone(),
                    json!({"rate_hz": s.rate_hz(w), "publishers": s.publishers,
                           "heard": s.heard(), "subscribers": s.subscribers,
                           "lost": s.lost()}),
                )
            })
            .collect();
        let now = mono_ns();
        let services: serde_json::Map<String, Value> = self
            .services
            .iter()
            .map(|(k, s)| {
                let (state, detail, age, min, mout) = match &s.health {
                    Some((h, t)) => (
                        ServiceState::from_u64(h.state).name(),
                        h.detail.as_str().to_string(),
                        Some(now.saturating_sub(*t) as f64 * 1e-6),
                        Some(h.messages_in),
                        Some(h.messages_out),
                    ),
                    None => ("unknown", String::new(), None, None, None),
                };
                (
                    k.clone(),
                    json!({"state": state, "detail": detail, "health_age_ms": age,
                           "messages_in": min, "messages_out": mout, "pids": s.pids,
                           "cpu_percent": s.cpu_percent, "rss_kib": s.rss_kib}),
                )
            })
            .collect();
        let (hops, e2e) = self.hops.json();
        json!({"window_s": w, "topics": topics, "hops": hops, "end_to_end": e2e,
               "services": services})
    }

    /// The plain-text table.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let w = self.window_ns as f64 * 1e-9;
        let mut o = String::new();
        let _ = writeln!(
            o,
            "{:<24} {:>9} {:>5} {:>6} {:>5} {:>6}",
            "TOPIC", "rate_hz", "pubs", "heard", "subs", "lost"
        );
        for (k, s) in &self.topics {
            let _ = writeln!(
                o,
                "{:<24} {:>9.1} {:>5} {:>6} {:>5} {:>6}",
                k,
                s.rate_hz(w),
                s.publishers,
                s.heard(),
                s.subscribers,
                s.lost()
            );
        }
        let _ = writeln!(
            o,
            "\n{:<32} {:>9} {:>9} {:>9} {:>7}",
            "HOP (us)", "p50", "p99", "max", "count"
        );
        let mut rows: Vec<(String, uam_stats::Summary)> = self
            .hops
            .hops
            .iter()
            .map(|(k, v)| (k.clone(), v.summary()))
            .collect();
        rows.push(("end-to-end".into(), self.hops.end_to_end.summary()));
        for (k, v) in &self.hops.by_sink {
            rows.push((format!("end-to-end via {k}"), v.summary()));
        }
        for (k, s) in rows {
            let _ = writeln!(
                o,
                "{:<32} {:>9.1} {:>9.1} {:>9.1} {:>7}",
                k, s.p50, s.p99, s.max, s.count
            );
        }
        let _ = writeln!(
            o,
            "\n{:<16} {:<9} {:>8} {:>6} {:>9}  detail",
            "SERVICE", "state", "pid", "cpu%", "rss_MiB"
        );
        for (k, s) in &self.services {
            let state = s
                .health
                .as_ref()
                .map_or("-", |(h, _)| ServiceState::from_u64(h.state).name());
            let detail = s
                .health
                .as_ref()
                .map_or(String::new(), |(h, _)| h.detail.as_str().to_string());
            let pid = s.pids.first().map_or("-".into(), |p| p.to_string());
            let cpu = s.cpu_percent.map_or("-".into(), |c| format!("{c:.1}"));
            let rss = s
                .rss_kib
                .map_or("-".into(), |r| format!("{:.1}", r as f64 / 1024.0));
            let _ = writeln!(o, "{k:<16} {state:<9} {pid:>8} {cpu:>6} {rss:>9}  {detail}");
        }
        o
    }
}

fn drain(
    taps: &[Box<dyn Tap>],
    topics: &mut BTreeMap<String, TopicStat>,
    hops: &mut HopStats,
    services: &mut BTreeMap<String, ServiceStat>,
) {
    for t in taps {
        let name = t.topic();
        let stat = topics.entry(name.to_string()).or_default();
        t.drain(&mut |m, meta| {
            stat.add(meta.publisher, meta.seq, meta.recv_ns);
            if let Some(h) = m.as_any().downcast_ref::<HopTrace>() {
                hops.add(h, meta.recv_ns);
            } else if let Some(h) = m.as_any().downcast_ref::<Health>()
                && let Some(svc) = name.strip_prefix("health/")
            {
                services.entry(svc.to_string()).or_default().health = Some((*h, meta.recv_ns));
            }
        });
    }
}

/// Runs `uam top`.
pub fn run(a: TopArgs) -> Result<()> {
    #[cfg(feature = "zenoh")]
    if let Some(endpoint) = &a.ground.zenoh {
        return crate::live::zenoh::top(&a.ground, endpoint, a.once, a.json, a.window);
    }
    let mut m = Monitor::new(&a.ipc_prefix, a.window)?;
    m.refresh();
    if a.once {
        let end = mono_ns() + (a.window.max(0.1) * 1e9) as u64;
        m.pump_until(end)?;
        m.refresh();
        if a.json {
            println!("{}", m.json());
        } else {
            print!("{}", m.table());
        }
        return Ok(());
    }
    loop {
        if !m.pump_until(mono_ns() + 1_000_000_000)? {
            return Ok(());
        }
        m.discover()?;
        m.refresh();
        if a.json {
            println!("{}", m.json());
        } else {
            print!("\x1b[2J\x1b[H{}", m.table());
        }
    }
}
