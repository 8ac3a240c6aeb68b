//! `uam sitl --vehicles N`: N complete stacks (each its own IPC prefix,
//! simulator, target, services and `uam-zenoh-bridge`), watched from one
//! ground Zenoh router.
//!
//! - Each vehicle is a `uam sitl --zenoh-bridge` of its own, in its own run
//!   folder (`OUT/uav1`, ...), so each is supervised, recorded and judged
//!   exactly as a single run is.
//! - As root, each vehicle runs inside its own network namespace, joined to
//!   the ground by a veth pair: its bridge reaches the router over a real
//!   network interface. Without root, everything shares loopback, and the
//!   first line says so.
//! - The ground is a Zenoh router in this process, listening on
//!   `tcp/0.0.0.0:PORT`; `uam top --zenoh tcp/127.0.0.1:PORT` sees every
//!   vehicle through it. It applies the bridge's freshness rule: a sample
//!   older than the airframe's `zenoh.max_age_ms` at arrival is counted,
//!   never delivered.
//! - `--link-cut uav2@3+3` takes a vehicle's veth down (`ip link set ...
//!   down`) 3 s after the ground first sees every vehicle, for 3 s, and
//!   measures how long after link-up its state is back.
//! - The result is `OUT/fleet.json` and a table: per vehicle its verdict,
//!   the state rate and age seen on the ground, the stale samples dropped,
//!   and each link cut.

use std::fmt;
use std::str::FromStr;

use anyhow::Result;

use crate::launcher::{SitlArgs, Verdict};

/// A link cut of `--link-cut VEHICLE@S+D`: wall seconds after the ground
/// first sees every vehicle, and for how long.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkCut {
    /// The vehicle (`uav2`).
    pub vehicle: String,
    /// When the link goes down, s after every vehicle was seen.
    pub at_s: f64,
    /// How long it stays down, s.
    pub for_s: f64,
}

impl FromStr for LinkCut {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}`: expected VEHICLE@S+D, e.g. uav2@3+3 (wall seconds)");
        let (vehicle, when) = s.split_once('@').ok_or_else(bad)?;
        let (at, dur) = when.split_once('+').ok_or_else(bad)?;
        let at_s: f64 = at.trim().parse().map_err(|_| bad())?;
        let for_s: f64 = dur.trim().parse().map_err(|_| bad())?;
        if vehicle.is_empty() || !(at_s.is_finite() && at_s >= 0.0) {
            return Err(bad());
        }
        if !(for_s.is_finite() && for_s > 0.0 && for_s <= 600.0) {
            return Err(format!("`{s}`: the cut lasts (0, 600] s"));
        }
        Ok(LinkCut {
            vehicle: vehicle.to_string(),
            at_s,
            for_s,
        })
    }
}

impl fmt::Display for LinkCut {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}+{}", self.vehicle, self.at_s, self.for_s)
    }
}

/// The vehicles' names: `uav1` to `uavN`.
pub fn vehicle_names(n: u32) -> Vec<String> {
    (1..=n).map(|i| format!("uav{i}")).collect()
}

/// Runs `uam sitl --vehicles N`.
pub fn sitl(a: SitlArgs) -> Result<Verdict> {
    #[cfg(feature = "zenoh")]
    {
        run::sitl(a)
    }
    #[cfg(not(feature = "zenoh"))]
    {
        anyhow::bail!(
            "--vehicles {} / --link-cut: the vehicles reach the ground over the Zenoh bridge, \
             which this uam was built without; build it with the feature `zenoh` \
             (cargo run --release --features zenoh --bin uam -- sitl --vehicles {})",
            a.vehicles,
            a.vehicles
        )
    }
}

#[cfg(feature = "zenoh")]
mod run {
    use std::collections::BTreeMap;
    use std::fs::File;
    use std::path::{Path, PathBuf};
    use std::process::{Child, Command, Stdio};
    use std::time::{Duration, Instant};

    use anyhow::{Context, Result, bail};
    use nix::sys::signal::{Signal, kill};
    use nix::unistd::Pid;
    use serde_json::{Value, json};
    use uam_msgs::UamState;
    use uam_zenoh_bridge::ground::Ground;
    use uam_zenoh_bridge::netns::{self, VethNs};
    use uam_zenoh_bridge::session;
    use uam_zenoh_bridge::{Drop as Dropped, Freshness};

    use super::{LinkCut, vehicle_names};
    use crate::binaries;
    use crate::launcher::{SitlArgs, Verdict, ZENOH_SERVICE, load_airframe, services_for};

    /// A vehicle's `uam sitl`, stopped (SIGTERM, then SIGKILL) when dropped.
    struct Vehicle {
        name: String,
        out: PathBuf,
        child: Child,
        exited: Option<std::process::ExitStatus>,
        net: Option<VethNs>,
        seen: Seen,
    }

    impl Drop for Vehicle {
        fn drop(&mut self) {
            if self.exited.is_some() {
                return;
            }
            let pid = Pid::from_raw(self.child.id() as i32);
            let _ = kill(pid, Signal::SIGTERM);
            let end = Instant::now() + Duration::from_secs(10);
            while Instant::now() < end {
                if let Ok(Some(_)) = self.child.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }

    /// What the ground saw of one vehicle.
    #[derive(Default)]
    struct Seen {
        states: u64,
        first: Option<Instant>,
        last: Option<Instant>,
        last_seq: Option<u64>,
        max_age_ns: u64,
        age_sum_ns: u128,
        topics: BTreeMap<String, u64>,
        /// States published after its link went down that arrived before
        /// it came up (none can).
        during_cut: u64,
        /// The largest jump in `header.seq` between two delivered states.
        max_seq_gap: u64,
    }

    /// A link cut's progress.
    struct CutRun {
        cut: LinkCut,
        down_at: Option<Instant>,
        /// When it went down, ns since the Unix epoch (the clock Zenoh's
        /// HLC stamps follow on this machine).
        down_unix_ns: u64,
        up_at: Option<Instant>,
        seq_before: Option<u64>,
        back_after_s: Option<f64>,
        not_delivered: Option<u64>,
    }

    fn unix_ns() -> u64 {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64)
    }

    fn free_port() -> Result<u16> {
        Ok(std::net::TcpListener::bind("0.0.0.0:0")
            .context("finding a free TCP port for the ground router")?
            .local_addr()?
            .port())
    }

    pub(super) fn sitl(a: SitlArgs) -> Result<Verdict> {
        if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= 100.0) {
            bail!("--speed {}: must be in (0, 100]", a.speed);
        }
        if a.gcs.is_some() {
            bail!("--gcs: one ground station per vehicle; not with --vehicles");
        }
        let names = vehicle_names(a.vehicles);
        for c in &a.link_cuts {
            if !names.contains(&c.vehicle) {
                bail!(
                    "--link-cut {c}: no vehicle `{}` (the vehicles are uav1 to uav{})",
                    c.vehicle,
                    a.vehicles
                );
            }
        }
        let mut set = a.set.clone();
        if let Some(m) = &a.mode {
            set.push(format!("planner.mode={m}"));
        }
        let airframe = load_airframe(&a.airframe, &set)?;
        let max_age_ms = airframe.zenoh.max_age_ms;
        let state_hz = airframe.rates.mocap_hz * a.speed;
        let scenario = match &a.scenario {
            Some(p) => crate::launcher::Scenario::load(p, &[], Some(&airframe))?,
            None => crate::launcher::Scenario::paper(Some(&airframe))?,
        };
        // Every vehicle runs these faults: checked once, before anything starts.
        crate::launcher::check_faults(&a.faults, &airframe, &scenario)?;
        let duration_s = scenario.sim.duration_s;
        let out = match &a.out {
            Some(d) => d.clone(),
            None => PathBuf::from("runs").join(format!(
                "{}-fleet{}",
                crate::launcher::chrono_like_stamp(),
                a.vehicles
            )),
        };
        std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
        // Build (under cargo run) or find every binary once; the vehicles
        // then take them from beside this uam.
        let mut bins: Vec<&str> = vec!["uam-simulator"];
        bins.extend(services_for(a.mocap));
        bins.push(ZENOH_SERVICE);
        binaries::resolve(&binaries::source()?, &bins, a.quiet)?;
        let uam = std::env::current_exe().context("locating the uam binary")?;

        let use_netns = netns::available();
        if !use_netns && !a.link_cuts.is_empty() {
            bail!(
                "--link-cut needs each vehicle in its own network namespace: run as root, with iproute2's `ip`"
            );
        }
        let port = free_port()?;
        let router = session::open_router(&[format!("tcp/0.0.0.0:{port}")])?;
        crate::say!(
            "uam sitl: {} vehicles ({}), speed {}x; ground Zenoh router on tcp/0.0.0.0:{port} \
             (watch: uam top --zenoh tcp/127.0.0.1:{port}); runs in {}",
            a.vehicles,
            if use_netns {
                "each in its own network namespace, over a veth pair"
            } else {
                "over loopback: not root, so no network namespaces"
            },
            a.speed,
            out.display()
        );

        let mut vehicles = Vec::new();
        for name in &names {
            let net = if use_netns {
                Some(VethNs::new("fleet")?)
            } else {
                None
            };
            let ground_addr = net.as_ref().map_or("127.0.0.1", |n| n.outer_addr.as_str());
            let vout = out.join(name);
            std::fs::create_dir_all(&vout)?;
            let log = File::create(out.join(format!("{name}.log")))?;
            let mut cmd = match &net {
                Some(n) => n.command(&uam),
                None => Command::new(&uam),
            };
            cmd.arg("sitl")
                .arg("--zenoh-bridge")
                .args(["--speed", &a.speed.to_string()])
                .arg("--expect")
                .arg(format!("{:?}", a.expect).to_lowercase())
                .args(["--mocap", a.mocap.name()])
                .arg("--out")
                .arg(&vout);
            if let Some(p) = &a.airframe {
                cmd.arg("--airframe").arg(std::path::absolute(p)?);
            }
            if let Some(p) = &a.scenario {
                cmd.arg("--scenario").arg(std::path::absolute(p)?);
            }
            for s in &set {
                cmd.args(["--set", s]);
            }
            // Every vehicle gets the same faults, on its own sim clock.
            for f in &a.faults {
                cmd.args(["--fault", &f.to_string()]);
            }
            cmd.args(["--set", &format!("zenoh.vehicle={name}")])
                .args(["--set", "zenoh.mode=\"peer\""])
                .args([
                    "--set",
                    &format!("zenoh.connect=[\"tcp/{ground_addr}:{port}\"]"),
                ])
                .env("UAM_NO_BUILD", "1")
                .env_remove("UAM_SITL_SPEED")
                .stdin(Stdio::null())
                .stdout(log.try_clone()?)
                .stderr(log);
            let child = cmd
                .spawn()
                .with_context(|| format!("starting {name}'s uam sitl"))?;
            if !a.quiet {
                crate::say!(
                    "uam sitl: {name} started{} (log {})",
                    net.as_ref()
                        .map(|n| format!(
                            " in network namespace {} ({} ↔ ground {})",
                            n.ns, n.inner_addr, n.outer_addr
                        ))
                        .unwrap_or_default(),
                    out.join(format!("{name}.log")).display()
                );
            }
            vehicles.push(Vehicle {
                name: name.clone(),
                out: vout,
                child,
                exited: None,
                net,
                seen: Seen::default(),
            });
        }

        let mut ground = Ground::new(router, "uam/**", Freshness::new(max_age_ms, 100.0))?;
        let mut cuts: Vec<CutRun> = a
            .link_cuts
            .iter()
            .map(|c| CutRun {
                cut: c.clone(),
                down_at: None,
                down_unix_ns: 0,
                up_at: None,
                seq_before: None,
                back_after_s: None,
                not_delivered: None,
            })
            .collect();
        let started = Instant::now();
        let limit = Duration::from_secs_f64(duration_s / a.speed + 180.0);
        let mut all_seen: Option<Instant> = None;
        let mut next_print = Instant::now() + Duration::from_secs(1);
        let mut window: BTreeMap<String, u64> = BTreeMap::new();
        let mut window_start = Instant::now();
        loop {
            if let Some(arr) = ground.recv(Duration::from_millis(20)) {
                let now = Instant::now();
                if let Some(v) = vehicles.iter_mut().find(|v| v.name == arr.vehicle) {
                    *v.seen.topics.entry(arr.topic.clone()).or_default() += 1;
                    if arr.topic == "state" {
                        let seq = arr.decode::<UamState>().map(|m| m.header.seq).ok();
                        // Sent (HLC) after the link went down, and here
                        // before it came up: only possible if the cut leaked.
                        let sent_ns = arr.now_ns.saturating_sub(arr.age_ns);
                        let down = cuts.iter().any(|c| {
                            c.cut.vehicle == v.name
                                && c.down_at.is_some()
                                && c.up_at.is_none()
                                && sent_ns > c.down_unix_ns
                        });
                        let s = &mut v.seen;
                        s.states += 1;
                        s.first.get_or_insert(now);
                        s.last = Some(now);
                        s.max_age_ns = s.max_age_ns.max(arr.age_ns);
                        s.age_sum_ns += arr.age_ns as u128;
                        if down {
                            s.during_cut += 1;
                        }
                        if let (Some(prev), Some(seq)) = (s.last_seq, seq) {
                            s.max_seq_gap = s.max_seq_gap.max(seq.saturating_sub(prev));
                        }
                        if let Some(seq) = seq {
                            s.last_seq = Some(seq);
                        }
                        *window.entry(v.name.clone()).or_default() += 1;
                        for c in cuts.iter_mut().filter(|c| c.cut.vehicle == v.name) {
                            if let (Some(up), None) = (c.up_at, c.back_after_s) {
                                c.back_after_s = Some(now.duration_since(up).as_secs_f64());
                                c.not_delivered = match (c.seq_before, seq) {
                                    (Some(b), Some(s)) => Some(s.saturating_sub(b + 1)),
                                    _ => None,
                                };
                                if !a.quiet {
                                    crate::say!(
                                        "ground: {} back {:.0} ms after link-up ({} states not delivered)",
                                        c.cut.vehicle,
                                        c.back_after_s.unwrap_or(0.0) * 1e3,
                                        c.not_delivered.map_or("?".into(), |n| n.to_string())
                                    );
                                }
                            }
                        }
                    }
                }
            }
            let now = Instant::now();
            if all_seen.is_none() && vehicles.iter().all(|v| v.seen.states > 0) {
                all_seen = Some(now);
                if !a.quiet {
                    crate::say!(
                        "ground: all {} vehicles seen, {:.1} s after the start",
                        vehicles.len(),
                        now.duration_since(started).as_secs_f64()
                    );
                }
            }
            if let Some(t0) = all_seen {
                for c in &mut cuts {
                    let v = vehicles
                        .iter()
                        .find(|v| v.name == c.cut.vehicle)
                        .context("a cut's vehicle")?;
                    let net = v.net.as_ref().context("a cut without a namespace")?;
                    if c.down_at.is_none() && now >= t0 + Duration::from_secs_f64(c.cut.at_s) {
                        net.set_link(false)?;
                        c.down_at = Some(now);
                        c.down_unix_ns = unix_ns();
                        c.seq_before = v.seen.last_seq;
                        if !a.quiet {
                            crate::say!(
                                "ground: {} link down ({}) for {} s",
                                c.cut.vehicle,
                                net.outer_if,
                                c.cut.for_s
                            );
                        }
                    }
                    if let (Some(d), None) = (c.down_at, c.up_at)
                        && now >= d + Duration::from_secs_f64(c.cut.for_s)
                    {
                        net.set_link(true)?;
                        c.up_at = Some(now);
                        if !a.quiet {
                            crate::say!("ground: {} link up", c.cut.vehicle);
                        }
                    }
                }
            }
            if now >= next_print {
                let dt = now.duration_since(window_start).as_secs_f64();
                if !a.quiet {
                    let line: Vec<String> = vehicles
                        .iter()
                        .map(|v| {
                            let n = window.get(&v.name).copied().unwrap_or(0);
                            format!("{} state {:.0} Hz", v.name, n as f64 / dt)
                        })
                        .collect();
                    crate::say!(
                        "ground {:5.1} s: {} (stale dropped {})",
                        now.duration_since(started).as_secs_f64(),
                        line.join(", "),
                        ground.stats.drops_for(Dropped::Stale)
                    );
                }
                window.clear();
                window_start = now;
                next_print = now + Duration::from_secs(1);
            }
            for v in &mut vehicles {
                if v.exited.is_none() {
                    v.exited = v.child.try_wait()?;
                }
            }
            if vehicles.iter().all(|v| v.exited.is_some()) {
                break;
            }
            if now.duration_since(started) > limit {
                bail!(
                    "the vehicles did not finish within {:.0} s; logs in {}",
                    limit.as_secs_f64(),
                    out.display()
                );
            }
        }
        // A cut still running when the runs ended: bring the link back.
        for c in &cuts {
            if c.down_at.is_some()
                && c.up_at.is_none()
                && let Some(n) = vehicles
                    .iter()
                    .find(|v| v.name == c.cut.vehicle)
                    .and_then(|v| v.net.as_ref())
            {
                let _ = n.set_link(true);
            }
        }
        summarize(
            &a, &out, &vehicles, &cuts, &ground, state_hz, max_age_ms, use_netns,
        )
    }

    fn report_of(dir: &Path) -> Option<Value> {
        let text = std::fs::read_to_string(dir.join("report.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    #[allow(clippy::too_many_arguments)]
    fn summarize(
        a: &SitlArgs,
        out: &Path,
        vehicles: &[Vehicle],
        cuts: &[CutRun],
        ground: &Ground,
        state_hz: f64,
        max_age_ms: f64,
        use_netns: bool,
    ) -> Result<Verdict> {
        let mut why = Vec::new();
        let mut rows = Vec::new();
        let mut table = format!(
            "{:<8} {:<8} {:>9} {:>11} {:>10} {:>10} {:>8}  link cuts\n",
            "vehicle", "exit", "grasp s", "state Hz", "age ms", "max ms", "dropped"
        );
        for v in vehicles {
            let code = v.exited.and_then(|s| s.code());
            let report = report_of(&v.out);
            let grasp_s = report
                .as_ref()
                .and_then(|r| r.get("grasp_time_s"))
                .and_then(Value::as_f64);
            let s = &v.seen;
            let rate = match (s.first, s.last) {
                (Some(f), Some(l)) if s.states > 1 && l > f => {
                    (s.states - 1) as f64 / l.duration_since(f).as_secs_f64()
                }
                _ => 0.0,
            };
            let mean_age_ms = if s.states > 0 {
                s.age_sum_ns as f64 / s.states as f64 * 1e-6
            } else {
                0.0
            };
            // Drops of its state, for any reason (stale, future, layout).
            let stale = ground
                .stats
                .topics
                .get(&format!("{}/state", v.name))
                .map_or(0, |t| t.dropped);
            let my_cuts: Vec<Value> = cuts
                .iter()
                .filter(|c| c.cut.vehicle == v.name)
                .map(|c| {
                    json!({
                        "at_s": c.cut.at_s,
                        "for_s": c.cut.for_s,
                        "applied": c.up_at.is_some(),
                        "back_after_s": c.back_after_s,
                        "not_delivered": c.not_delivered,
                    })
                })
                .collect();
            let cut_text: Vec<String> = cuts
                .iter()
                .filter(|c| c.cut.vehicle == v.name)
                .map(|c| match c.back_after_s {
                    Some(b) => format!("{} s down, back after {:.2} s", c.cut.for_s, b),
                    None => format!("{} s down, never back", c.cut.for_s),
                })
                .collect();
            if code != Some(0) {
                why.push(format!(
                    "{}: uam sitl exited {} (see {}.log)",
                    v.name,
                    code.map_or("by a signal".into(), |c| c.to_string()),
                    out.join(&v.name).display()
                ));
            }
            if s.states == 0 {
                why.push(format!("{}: the ground saw no state", v.name));
            }
            for c in cuts.iter().filter(|c| c.cut.vehicle == v.name) {
                match c.back_after_s {
                    Some(b) if b <= 2.0 => {}
                    Some(b) => why.push(format!(
                        "{}: state back {b:.2} s after link-up (> 2 s)",
                        v.name
                    )),
                    None => why.push(format!("{}: state never back after the cut", v.name)),
                }
            }
            table.push_str(&format!(
                "{:<8} {:<8} {:>9} {:>11} {:>10.2} {:>10.1} {:>8}  {}\n",
                v.name,
                code.map_or("signal".into(), |c| c.to_string()),
                grasp_s.map_or("-".into(), |g| format!("{g:.2}")),
                format!("{rate:.1}/{state_hz:.0}"),
                mean_age_ms,
                s.max_age_ns as f64 * 1e-6,
                stale,
                cut_text.join("; ")
            ));
            rows.push(json!({
                "vehicle": v.name,
                "run": v.out.display().to_string(),
                "netns": v.net.as_ref().map(|n| n.ns.clone()),
                "exit_code": code,
                "grasp_time_s": grasp_s,
                "states": s.states,
                "state_hz": rate,
                "state_hz_expected": state_hz,
                "age_mean_ms": mean_age_ms,
                "age_max_ms": s.max_age_ns as f64 * 1e-6,
                "stale_dropped": stale,
                "states_during_cut": s.during_cut,
                "max_seq_gap": s.max_seq_gap,
                "topics": s.topics,
                "link_cuts": my_cuts,
            }));
        }
        let doc = json!({
            "vehicles": rows,
            "network_namespaces": use_netns,
            "max_age_ms": max_age_ms,
            "speed": a.speed,
            "dropped": ground.stats.drops.iter().map(|(k, n)| (k.name().to_string(), *n)).collect::<BTreeMap<_, _>>(),
        });
        let path = out.join("fleet.json");
        std::fs::write(&path, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("writing {}", path.display()))?;
        crate::say!("\n{table}uam sitl: fleet summary in {}", path.display());
        if why.is_empty() {
            crate::say!("uam sitl: every vehicle met {:?}", a.expect);
            Ok(Verdict::Met)
        } else {
            for w in &why {
                crate::say!("uam sitl: {w}");
            }
            Ok(Verdict::NotMet(why))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_link_cut_is_read_as_vehicle_start_and_length() {
        let c: LinkCut = "uav2@3+15".parse().unwrap();
        assert_eq!(
            c,
            LinkCut {
                vehicle: "uav2".into(),
                at_s: 3.0,
                for_s: 15.0
            }
        );
        assert_eq!(c.to_string(), "uav2@3+15");
        for bad in [
            "uav2",
            "uav2@3",
            "@3+3",
            "uav2@-1+3",
            "uav2@3+0",
            "uav2@x+3",
        ] {
            assert!(bad.parse::<LinkCut>().is_err(), "{bad}");
        }
        assert_eq!(vehicle_names(3), ["uav1", "uav2", "uav3"]);
    }
}
