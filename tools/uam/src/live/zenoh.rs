//! The ground side over Zenoh, for `uam top --zenoh` and `uam echo
//! --zenoh`: no shared memory, only a Zenoh session connected to a
//! vehicle's bridge (or a router), and the bridge's freshness rule (a
//! sample older than `--max-age-ms` at arrival is counted, never shown).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow};
use serde_json::{Value, json};
use uam_config::Zenoh;
use uam_msgs::{Health, HopTrace, ServiceState, counters, topics};
use uam_stats::Window;
use uam_zenoh_bridge::ground::{Arrival, Ground};
use uam_zenoh_bridge::{Drop, Freshness, key, session};

use crate::command::top::{HopStats, TopicStat};

/// How the ground joins: `--zenoh ENDPOINT`, `--zenoh-config FILE`,
/// `--max-age-ms`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct GroundArgs {
    /// Read over Zenoh from a vehicle's bridge (or a router) at this endpoint
    /// (`tcp/192.168.1.20:7447`), without shared memory.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh: Option<String>,
    /// A Zenoh JSON5 configuration file for the ground session (TLS,
    /// scouting); `--zenoh` is added to its endpoints.
    #[arg(long, value_name = "FILE", requires = "zenoh")]
    pub zenoh_config: Option<PathBuf>,
    /// Samples older than this at arrival (Zenoh HLC time) are dropped and
    /// counted, ms.
    #[arg(long, value_name = "MS", default_value_t = 500.0, requires = "zenoh")]
    pub max_age_ms: f64,
}

/// Opens the ground session of `a` on `expr`, waiting up to 10 s for the link.
pub fn open(a: &GroundArgs, endpoint: &str, expr: &str) -> Result<Ground> {
    let z = Zenoh {
        connect: vec![endpoint.to_string()],
        config_file: a
            .zenoh_config
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
        ..Zenoh::default()
    };
    let s = session::open(&z)?;
    if !session::wait_linked(&s, Duration::from_secs(10)) {
        eprintln!("uam: no Zenoh link to {endpoint} yet; waiting for samples");
    }
    Ok(Ground::new(s, expr, Freshness::new(a.max_age_ms, 100.0))?)
}

/// The message of an arrival as JSON (its serde form); health gets its
/// counters by name as in `uam echo`.
pub fn to_json(a: &Arrival) -> Result<Value> {
    macro_rules! decode {
        ($($(#[$doc:meta])* $field:ident, $c:ident, $t:ty, $name:literal, $kind:ident;)*) => {
            match a.topic.as_str() {
                $($name => serde_json::to_value(a.decode::<$t>()?)?,)*
                t if t.starts_with("health/") => serde_json::to_value(a.decode::<Health>()?)?,
                t => return Err(anyhow!("`{t}` is no topic of the stack")),
            }
        };
    }
    let mut v = uam_msgs::for_each_topic!(decode);
    if a.topic.starts_with("health/") {
        crate::command::echo::name_counters(&mut v);
    }
    Ok(v)
}

/// `uam echo --zenoh ENDPOINT VEHICLE/TOPIC`.
pub fn echo(
    a: &GroundArgs,
    endpoint: &str,
    what: &str,
    json_lines: bool,
    count: Option<u64>,
) -> Result<()> {
    use std::io::Write;
    let (_, topic) = what.split_once('/').ok_or_else(|| {
        anyhow!("with --zenoh the topic is VEHICLE/TOPIC (e.g. uav1/state), got `{what}`")
    })?;
    if uam_msgs::topics::select(&[topic.to_string()]).is_err() {
        return Err(anyhow!(
            "`{topic}` is no topic of the stack (see `uam top`)"
        ));
    }
    let mut g = open(a, endpoint, &key::subscribe_expr(what))?;
    let mut out = std::io::stdout().lock();
    let limit = count.unwrap_or(u64::MAX);
    let mut printed = 0;
    // Ctrl-C ends the process as it is: nothing to clean up.
    while printed < limit {
        let Some(arrival) = g.recv(Duration::from_millis(100)) else {
            continue;
        };
        let v = to_json(&arrival)?;
        let line = if json_lines {
            v.to_string()
        } else {
            format!(
                "--- {}/{} seq {} age_us {}\n{}",
                arrival.vehicle,
                arrival.topic,
                v["header"]["seq"],
                arrival.age_ns / 1000,
                serde_json::to_string_pretty(&v).unwrap_or_default()
            )
        };
        if writeln!(out, "{line}").and_then(|_| out.flush()).is_err() {
            break;
        }
        printed += 1;
    }
    Ok(())
}

/// One topic of one vehicle, as the ground sees it.
#[derive(Debug, Default)]
struct Seen {
    rate: TopicStat,
    ages: Window,
}

/// What `uam top --zenoh` shows: every vehicle, its topics with rates and
/// Zenoh hop ages, and its services' health.
#[derive(Debug, Default)]
pub struct GroundTop {
    window_ns: u64,
    topics: BTreeMap<(String, String), Seen>,
    health: BTreeMap<(String, String), (Health, Instant)>,
    /// The vehicles' own hop latencies, from their `trace/hops` (each
    /// trace's stamps are one vehicle's clock: no clock offset enters).
    hops: BTreeMap<String, HopStats>,
}

impl GroundTop {
    /// A view over a sliding window of `window_s`.
    pub fn new(window_s: f64) -> Self {
        GroundTop {
            window_ns: (window_s.max(0.1) * 1e9) as u64,
            ..Default::default()
        }
    }

    /// Takes one arrival, received at monotonic `t_ns`.
    pub fn add(&mut self, a: &Arrival, t_ns: u64) {
        // Each sink publishes its own trace/hops, numbered on its own: the
        // rate is counted per sink, as `uam top` counts per publisher.
        let trace = (a.topic == topics::TRACE_HOPS.name())
            .then(|| a.decode::<HopTrace>().ok())
            .flatten();
        let publisher = trace.as_ref().map_or(0, |h| h.sink);
        let seen = self
            .topics
            .entry((a.vehicle.clone(), a.topic.clone()))
            .or_default();
        let seq = a
            .payload
            .get(..8)
            .map_or(0, |b| u64::from_ne_bytes(b.try_into().unwrap_or([0; 8])));
        seen.rate.add(publisher, seq, t_ns);
        seen.ages.push(t_ns, a.age_ns as f64 / 1e3);
        if let Some(h) = &trace {
            self.hops.entry(a.vehicle.clone()).or_default().add(h, t_ns);
        }
        if let Some(svc) = a.topic.strip_prefix("health/")
            && let Ok(h) = a.decode::<Health>()
        {
            self.health
                .insert((a.vehicle.clone(), svc.to_string()), (h, Instant::now()));
        }
    }

    /// Forgets what is older than the window before `now_ns`.
    pub fn prune(&mut self, now_ns: u64) {
        let cut = now_ns.saturating_sub(self.window_ns);
        for s in self.topics.values_mut() {
            s.rate.prune(cut);
            s.ages.prune(cut);
        }
        for h in self.hops.values_mut() {
            h.prune(cut);
        }
    }

    /// The view as JSON: `{"window_s", "vehicles": {"<v>": {"topics":
    /// {"<t>": {"rate_hz", "age_us": {p50_us, p99_us, max_us, count}}},
    /// "services": {"<s>": {"state", "detail", "health_age_ms",
    /// "counters"}}, "hops": {"<hop>": {p50_us, ...}}, "end_to_end": {...}}},
    /// "dropped": {"<reason>": n}}` (hops as in `uam top`, from the
    /// vehicle's `trace/hops`).
    pub fn json(&self, drops: &uam_zenoh_bridge::Stats) -> Value {
        let window_s = self.window_ns as f64 * 1e-9;
        let mut vehicles = serde_json::Map::new();
        for ((v, t), s) in &self.topics {
            let e = vehicles
                .entry(v.clone())
                .or_insert_with(|| json!({"topics": {}, "services": {}}));
            e["topics"][t] = json!({
                "rate_hz": s.rate.rate_hz(window_s),
                "age_us": s.ages.summary().json_us(),
            });
        }
        for ((v, svc), (h, at)) in &self.health {
            let e = vehicles
                .entry(v.clone())
                .or_insert_with(|| json!({"topics": {}, "services": {}}));
            let state = ServiceState::try_from(h.state).map_or("?".to_string(), |s| s.to_string());
            let named: serde_json::Map<String, Value> = uam_msgs::NodeId::from_u64(h.node_id)
                .and_then(counters::names)
                .map(|n| {
                    n.iter()
                        .zip(h.counters)
                        .filter(|(n, _)| !n.is_empty())
                        .map(|(n, c)| (n.to_string(), json!(c)))
                        .collect()
                })
                .unwrap_or_default();
            e["services"][svc] = json!({
                "state": state,
                "detail": h.detail.as_str(),
                "health_age_ms": at.elapsed().as_secs_f64() * 1e3,
                "counters": named,
            });
        }
        for (v, h) in &self.hops {
            let e = vehicles
                .entry(v.clone())
                .or_insert_with(|| json!({"topics": {}, "services": {}}));
            let (hops, e2e) = h.json();
            e["hops"] = hops;
            e["end_to_end"] = e2e;
        }
        let dropped: serde_json::Map<String, Value> = Drop::ALL
            .iter()
            .map(|d| (d.name().to_string(), json!(drops.drops_for(*d))))
            .collect();
        json!({"window_s": window_s, "vehicles": vehicles, "dropped": dropped})
    }

    /// The view as a table.
    pub fn table(&self, drops: &uam_zenoh_bridge::Stats) -> String {
        let v = self.json(drops);
        let mut s = String::new();
        let empty = serde_json::Map::new();
        let vehicles = v["vehicles"].as_object().unwrap_or(&empty);
        if vehicles.is_empty() {
            s.push_str("no vehicle seen yet\n");
        }
        for (name, veh) in vehicles {
            s.push_str(&format!("vehicle {name}\n"));
            s.push_str(&format!(
                "  {:<28} {:>9} {:>10} {:>10} {:>10}\n",
                "topic", "rate Hz", "age p50", "age p99", "age max"
            ));
            for (t, x) in veh["topics"].as_object().unwrap_or(&empty) {
                let a = &x["age_us"];
                s.push_str(&format!(
                    "  {:<28} {:>9.1} {:>8.0}µs {:>8.0}µs {:>8.0}µs\n",
                    t,
                    x["rate_hz"].as_f64().unwrap_or(0.0),
                    a["p50_us"].as_f64().unwrap_or(0.0),
                    a["p99_us"].as_f64().unwrap_or(0.0),
                    a["max_us"].as_f64().unwrap_or(0.0)
                ));
            }
            let hops = veh["hops"].as_object().unwrap_or(&empty);
            if !hops.is_empty() {
                s.push_str(&format!(
                    "  {:<28} {:>9} {:>10} {:>10} {:>10}\n",
                    "hop (onboard)", "count", "p50", "p99", "max"
                ));
                let e2e = std::iter::once(("end-to-end", &veh["end_to_end"]));
                for (h, x) in hops.iter().map(|(k, v)| (k.as_str(), v)).chain(e2e) {
                    s.push_str(&format!(
                        "  {:<28} {:>9} {:>8.0}µs {:>8.0}µs {:>8.0}µs\n",
                        h,
                        x["count"].as_u64().unwrap_or(0),
                        x["p50_us"].as_f64().unwrap_or(0.0),
                        x["p99_us"].as_f64().unwrap_or(0.0),
                        x["max_us"].as_f64().unwrap_or(0.0)
                    ));
                }
            }
            for (svc, x) in veh["services"].as_object().unwrap_or(&empty) {
                s.push_str(&format!(
                    "  {:<16} {:<9} {}\n",
                    svc,
                    x["state"].as_str().unwrap_or(""),
                    x["detail"].as_str().unwrap_or("")
                ));
            }
        }
        s.push_str(&format!("dropped at arrival: {}\n", v["dropped"]));
        s
    }
}

/// `uam top --zenoh ENDPOINT`.
pub fn top(
    a: &GroundArgs,
    endpoint: &str,
    once: bool,
    json_out: bool,
    window_s: f64,
) -> Result<()> {
    let mut g = open(a, endpoint, &key::vehicle_expr("*"))?;
    let mut view = GroundTop::new(window_s);
    let mut next_print =
        Instant::now() + Duration::from_secs_f64(if once { window_s } else { 1.0 });
    loop {
        if let Some(arrival) = g.recv(next_print.saturating_duration_since(Instant::now())) {
            view.add(&arrival, uam_runtime::mono_ns());
        }
        if Instant::now() >= next_print {
            view.prune(uam_runtime::mono_ns());
            let text = if json_out {
                format!("{}\n", view.json(&g.stats))
            } else {
                view.table(&g.stats)
            };
            if once {
                print!("{text}");
                return Ok(());
            }
            print!("{}{text}", if json_out { "" } else { "\x1b[2J\x1b[H" });
            next_print = Instant::now() + Duration::from_secs(1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uam_msgs::Message;
    use uam_zenoh_bridge::wire;

    fn arrival<T: Message>(topic: &str, m: &T) -> Arrival {
        Arrival {
            vehicle: "uav1".into(),
            topic: topic.into(),
            payload: wire::encode(m),
            attachment: Some(wire::attachment_of::<T>()),
            age_ns: 500_000,
            now_ns: 0,
        }
    }

    #[test]
    fn two_sinks_traces_are_counted_apart_and_their_hops_shown() {
        let mut view = GroundTop::new(2.0);
        // Two sinks at 100 Hz each for 1 s, numbered on their own.
        for i in 0..100u64 {
            for (sink, base) in [(3u64, 0u64), (4, 5000)] {
                let mut h = HopTrace {
                    sink,
                    ..Default::default()
                };
                h.header.seq = base + i;
                h.header.trace.origin_ns = 1_000;
                h.wire_ns = 301_000;
                view.add(&arrival("trace/hops", &h), 1_000_000_000 + i * 10_000_000);
            }
        }
        let v = view.json(&uam_zenoh_bridge::Stats::default());
        let rate = v["vehicles"]["uav1"]["topics"]["trace/hops"]["rate_hz"]
            .as_f64()
            .unwrap();
        assert!((rate - 200.0).abs() < 10.0, "{rate}");
        let e2e = &v["vehicles"]["uav1"]["end_to_end"];
        assert_eq!(e2e["count"], 200, "{e2e}");
        assert!(
            (e2e["p50_us"].as_f64().unwrap() - 300.0).abs() < 1.0,
            "{e2e}"
        );
    }
}
