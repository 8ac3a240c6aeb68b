//! `uam sitl` and `uam launch`: start the stack as separate processes, wait
//! for every READY, run, record, stop cleanly.

use crate::binaries;
use crate::children::{Children, Death};
use crate::cpu::{self, CpuMeter};
use crate::faults::{Action, Schedule};
use crate::policy::Policy;
use crate::supervise::Supervisor;
use anyhow::{Context, Result, bail};
use nix::sys::signal::Signal;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
pub(crate) use uam_config::{Airframe, Scenario};
use uam_faults::FaultSpec;
use uam_msgs::*;
use uam_record::recording::Recording;
use uam_record::{Ended, RunInfo, files};
use uam_recorder::writer::Writer;
use uam_runtime::{CommonArgs, Event, Flow, Input, Runtime, Timer};
use uam_simulator::MocapServe;

/// The mocap service, started (after the simulator, before the
/// estimator) when `uam sitl --mocap vrpn|natnet` has the simulator serve
/// its mocap over the network.
pub const MOCAP_SERVICE: &str = "uam-mocap";

/// The Zenoh bridge, started last with `--zenoh-bridge`; the simulator
/// does not wait for it (the mission does not depend on the link).
pub const ZENOH_SERVICE: &str = "uam-zenoh-bridge";

/// The four onboard services, in start order.
pub const SERVICES: [&str; 4] = [
    "uam-estimator",
    "uam-planner",
    "uam-arm-driver",
    "uam-mavlink-bridge",
];

/// Arguments of `uam sitl`.
#[derive(clap::Args, Debug, Clone)]
pub struct SitlArgs {
    /// Airframe file (default: the shipped paper airframe).
    #[arg(long, value_name = "FILE")]
    pub airframe: Option<PathBuf>,
    /// Scenario file (default: the shipped grasp-moving-target scenario).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Sim seconds per wall second.
    #[arg(long, env = "UAM_SITL_SPEED", default_value_t = 1.0)]
    pub speed: f64,
    /// What the run must show to exit 0: `grasp` (grasped, no velocity
    /// bound or joint limit broken), `none` (did not grasp: the weighted and
    /// NSB baselines), or `any` (it completed).
    #[arg(long, value_enum, default_value_t = Expect::Grasp)]
    pub expect: Expect,
    /// Run folder (default: a fresh folder under runs/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Planner mode (default: the airframe's).
    #[arg(long, value_parser = ["paper", "hard-limits", "weighted", "nsb"])]
    pub mode: Option<String>,
    /// Override an airframe key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print no progress.
    #[arg(long)]
    pub quiet: bool,
    /// Inject a fault (repeatable): `kill:SERVICE@T`, `term:SERVICE@T`,
    /// `stop:SERVICE@T+D`, `mocap-dropout:body|target@T+D`,
    /// `servo-silent:qJ@T+D`, `servo-reboot:qJ@T`, `mavlink-cut@T+D`,
    /// `pilot-override@T`, `pilot-offboard@T`, `autopilot-failsafe@T`
    /// (T and D in sim seconds).
    #[arg(long = "fault", value_name = "SPEC")]
    pub faults: Vec<FaultSpec>,
    /// How mocap reaches the estimator. `direct` (the default): the
    /// simulator publishes `mocap/body` and `mocap/target` itself; it is the
    /// fastest and what the paper's results use. `vrpn` or `natnet`: the
    /// simulator serves the same frames (rate, noise, latency, dropouts) as a
    /// VRPN tracker server (Z-up) or a NatNet/Motive server (Y-up) on
    /// 127.0.0.1, and `uam-mocap` runs as a sixth process reading them, as on
    /// the vehicle; its hop shows in the report's latencies.
    #[arg(long, value_enum, default_value_t = MocapServe::Direct)]
    pub mocap: MocapServe,
    /// Also send the emulated autopilot's MAVLink to a ground station at
    /// `udp:HOST:PORT`, e.g. QGroundControl's `udp:127.0.0.1:14550`: it sees
    /// the vehicle fly (and may command it, as on a real vehicle).
    #[arg(long, value_name = "udp:HOST:PORT", value_parser = gcs_spec)]
    pub gcs: Option<String>,
    /// Run N complete stacks, vehicles `uav1` to `uavN`, each with its own
    /// simulator, target and `uam-zenoh-bridge`, all watched from one
    /// ground Zenoh router (needs uam built with the feature `zenoh`). As
    /// root, each vehicle runs in its own network namespace, joined to the
    /// ground by a veth pair; otherwise all share loopback. `--fault`,
    /// `--set`, `--mode` and `--mocap` apply to every vehicle.
    #[arg(long, value_name = "N", default_value_t = 1,
          value_parser = clap::value_parser!(u32).range(1..=8))]
    pub vehicles: u32,
    /// With `--vehicles`: take VEHICLE's link to the ground down S wall
    /// seconds after the ground first sees every vehicle, for D seconds
    /// (`uav2@3+3`; repeatable). Needs the network namespaces (root).
    #[arg(long = "link-cut", value_name = "VEHICLE@S+D")]
    pub link_cuts: Vec<crate::fleet::LinkCut>,
    /// Also run `uam-zenoh-bridge` in the stack, with the airframe's
    /// `[zenoh]` table (`--vehicles` sets this for each vehicle).
    #[arg(long)]
    pub zenoh_bridge: bool,
}

/// A `--gcs` spec, checked as the simulator will read it.
fn gcs_spec(spec: &str) -> Result<String, uam_simulator::GcsSpecError> {
    uam_simulator::gcs_link_url(spec).map(|_| spec.to_string())
}

/// The outcome a run is expected to show (`uam sitl --expect`).
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Expect {
    /// Grasped, with no velocity-bound violation and no joint past a limit.
    Grasp,
    /// No grasp.
    None,
    /// Any outcome, as long as the run completed.
    Any,
}

/// How a run that completed measured up to [`Expect`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// The run met the expectation.
    Met,
    /// The run completed without meeting it; the reasons.
    NotMet(Vec<String>),
}

impl Expect {
    /// Judges a completed run's report.
    pub fn judge(self, r: &uam_report::report::Report) -> Verdict {
        let mut why = Vec::new();
        match self {
            Expect::Grasp => {
                if !r.grasped {
                    why.push("the gripper never closed on the target".to_string());
                }
                if r.velocity_bound_violations > 0 {
                    why.push(format!(
                        "{} reference components outside their velocity bounds",
                        r.velocity_bound_violations
                    ));
                }
                if r.joint_limit_max_excess_rad > uam_report::report::BOUND_TOL {
                    why.push(format!(
                        "a joint {:.4} rad past its limit",
                        r.joint_limit_max_excess_rad
                    ));
                }
            }
            Expect::None => {
                if r.grasped {
                    why.push("the run grasped the target".to_string());
                }
            }
            Expect::Any => {}
        }
        if why.is_empty() {
            Verdict::Met
        } else {
            Verdict::NotMet(why)
        }
    }
}

/// Arguments of `uam launch`.
#[derive(clap::Args, Debug, Clone)]
pub struct LaunchArgs {
    /// Airframe file (default: the shipped paper airframe).
    #[arg(long, value_name = "FILE")]
    pub airframe: Option<PathBuf>,
    /// IPC prefix of the stack.
    #[arg(long, env = "UAM_IPC_PREFIX", default_value = "")]
    pub ipc_prefix: String,
    /// Override an airframe key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Folder for the services' logs.
    #[arg(long, value_name = "DIR", default_value = "runs/launch-logs")]
    pub logs: PathBuf,
}

fn unique_prefix() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("sitl-{}-{:x}", std::process::id(), nanos)
}

fn now_unix() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

pub(crate) fn load_airframe(path: &Option<PathBuf>, set: &[String]) -> Result<Airframe> {
    Ok(match path {
        Some(p) => Airframe::load(p, set)?,
        None => Airframe::paper_with(set)?,
    })
}

/// What the progress line shows, from the messages as they are recorded.
#[derive(Debug, Default)]
struct Live {
    /// The last `sim/truth`.
    truth: Option<SimTruth>,
    /// The last `plan/status` that published references.
    status: Option<PlannerStatus>,
    /// `plan/body_velocity` messages so far.
    body_refs: u64,
}

impl Live {
    fn observe(&mut self, msg: &dyn std::any::Any) {
        if let Some(t) = msg.downcast_ref::<SimTruth>() {
            self.truth = Some(*t);
        } else if let Some(st) = msg.downcast_ref::<PlannerStatus>() {
            if st.published != 0 {
                self.status = Some(*st);
            }
        } else if msg.is::<BodyVelocityRef>() {
            self.body_refs += 1;
        }
    }
}

/// Drains `tap` into the recording and the progress line.
fn record(tap: &dyn uam_recorder::taps::Tap, writer: &mut Writer, live: &mut Live) {
    uam_recorder::taps::drain(tap, writer, &mut |m, _| live.observe(m));
}

/// Progress on the terminal: phase, sim time, EE error.
struct Progress {
    tty: bool,
    last: Instant,
    quiet: bool,
}

impl Progress {
    /// A line about an event (a fault, a restart), between progress lines.
    fn event(&mut self, line: &str) {
        if self.quiet {
            return;
        }
        if self.tty {
            crate::say_part!("\r\x1b[K");
        }
        crate::say!("uam sitl: {line}");
    }

    fn show(
        &mut self,
        live: &Live,
        duration_s: f64,
        restarts: &std::collections::BTreeMap<String, u32>,
    ) {
        if self.quiet
            || self.last.elapsed() < Duration::from_millis(if self.tty { 200 } else { 2000 })
        {
            return;
        }
        self.last = Instant::now();
        let t = live.truth.map_or(0.0, |r| r.header.stamp_ns as f64 * 1e-9);
        let st = live.status;
        let phase = st.map_or("init", |s| Phase::from_u64(s.phase).name());
        let err = st.map_or(f64::NAN, |s| s.ee_error_m);
        let cog = live.truth.map_or(f64::NAN, |r| r.cog_shift_m);
        let mut line = format!(
            "t {t:5.1}/{duration_s:.0} s  phase {phase:<9}  EE error {:6.1} mm  CoG shift {:5.1} mm  refs {}",
            err * 1e3,
            cog * 1e3,
            live.body_refs
        );
        if !restarts.is_empty() {
            let r: Vec<String> = restarts
                .iter()
                .map(|(s, n)| format!("{} {n}", s.trim_start_matches("uam-")))
                .collect();
            line.push_str(&format!("  restarts {}", r.join(", ")));
        }
        if self.tty {
            crate::say_part!("\r{line}   ");
            let _ = std::io::stdout().flush();
        } else {
            crate::say!("{line}");
        }
    }

    fn done(&self) {
        if self.tty && !self.quiet {
            crate::say!();
        }
    }
}

/// The outcome of [`run_stack`].
pub struct RunOutcome {
    /// Everything recorded.
    pub recording: Recording,
    /// How it ended.
    pub ended: Ended,
    /// A child's death, if that ended it.
    pub death: Option<Death>,
    /// The faults and when they were applied.
    pub injections: Vec<uam_record::Injection>,
    /// Restarts per service.
    pub restarts: std::collections::BTreeMap<String, u32>,
    /// Every restart.
    pub restart_log: Vec<uam_record::RestartRecord>,
    /// CPU use over the steady window.
    pub cpu: Option<uam_record::CpuUse>,
}

/// Runs `uam sitl`: `Ok` when the run completed, with its [`Verdict`];
/// `Err` when it could not run or did not complete.
pub fn sitl(a: SitlArgs) -> Result<Verdict> {
    if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= 100.0) {
        bail!("--speed {}: must be in (0, 100]", a.speed);
    }
    if a.vehicles > 1 || !a.link_cuts.is_empty() {
        return crate::fleet::sitl(a);
    }
    let mut set = a.set.clone();
    if let Some(m) = &a.mode {
        set.push(format!("planner.mode={m}"));
    }
    let airframe = load_airframe(&a.airframe, &set)?;
    let scenario = match &a.scenario {
        Some(p) => Scenario::load(p, &[], Some(&airframe))?,
        None => Scenario::paper(Some(&airframe))?,
    };
    check_faults(&a.faults, &airframe, &scenario)?;
    let mut services = services_for(a.mocap);
    if a.zenoh_bridge {
        services.push(ZENOH_SERVICE);
    }
    let names: Vec<&str> = std::iter::once("uam-simulator")
        .chain(services.iter().copied())
        .collect();
    let exes = binaries::resolve(&binaries::source()?, &names, a.quiet)?;
    let mode = airframe.planner.mode;
    let out = match &a.out {
        Some(d) => d.clone(),
        None => {
            let stamp = chrono_like_stamp();
            PathBuf::from("runs").join(format!("{stamp}-{}", mode.name()))
        }
    };
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let af_path = out.join(files::AIRFRAME);
    let sc_path = out.join(files::SCENARIO);
    std::fs::write(&af_path, toml::to_string(&airframe)?)
        .with_context(|| format!("writing {}", af_path.display()))?;
    std::fs::write(&sc_path, toml::to_string(&scenario)?)
        .with_context(|| format!("writing {}", sc_path.display()))?;
    let prefix = unique_prefix();
    if !a.quiet {
        crate::say!(
            "uam sitl: scenario `{}` ({:.0} s sim) on airframe `{}`, mode {}, speed {}x, IPC prefix {prefix}",
            scenario.name,
            scenario.sim.duration_s,
            airframe.name,
            mode.name(),
            a.speed
        );
    }
    let started = now_unix();
    // Until the run ends: what `uam report` needs if the launcher itself is
    // killed (the recording is on disk up to its last chunk).
    let provisional = RunInfo {
        mode: mode.name().to_string(),
        speed: a.speed,
        ipc_prefix: prefix.clone(),
        started_unix_s: started,
        sim_time_s: 0.0,
        ended: Ended::Interrupted,
        faults: Vec::new(),
        restarts: Default::default(),
        restart_log: Vec::new(),
        cpu: None,
    };
    std::fs::write(
        out.join(files::RUN),
        serde_json::to_string_pretty(&provisional)?,
    )?;
    let outcome = run_stack(
        &exes,
        &services,
        &prefix,
        &af_path,
        &sc_path,
        &out,
        &scenario,
        a.speed,
        a.quiet,
        &a.faults,
        a.mocap,
        a.gcs.as_deref(),
    )?;
    let sim_time_s = outcome
        .recording
        .truth
        .last()
        .map_or(0.0, |r| r.msg.header.stamp_ns as f64 * 1e-9);
    let info = RunInfo {
        mode: mode.name().to_string(),
        speed: a.speed,
        ipc_prefix: prefix,
        started_unix_s: started,
        sim_time_s,
        ended: outcome.ended.clone(),
        faults: outcome.injections.clone(),
        restarts: outcome.restarts.clone(),
        restart_log: outcome.restart_log.clone(),
        cpu: outcome.cpu.clone(),
    };
    std::fs::write(out.join(files::RUN), serde_json::to_string_pretty(&info)?)?;
    let report = write_outputs(
        &out,
        &outcome.recording,
        &airframe,
        &scenario,
        &info,
        !a.quiet,
    )?;
    if let Some(d) = outcome.death {
        bail!("{d}");
    }
    if outcome.ended == Ended::Interrupted {
        bail!("interrupted: partial results in {}", out.display());
    }
    let verdict = a.expect.judge(&report);
    if !a.quiet {
        match &verdict {
            Verdict::Met => crate::say!("uam sitl: expected {:?}: met", a.expect),
            Verdict::NotMet(why) => crate::say!(
                "uam sitl: expected {:?}: not met: {}",
                a.expect,
                why.join("; ")
            ),
        }
    }
    Ok(verdict)
}

/// Checks every `--fault` against the airframe (its joints) and the
/// scenario (its duration), before anything is built, written or started;
/// the error names the spec and what does not fit.
pub fn check_faults(faults: &[FaultSpec], airframe: &Airframe, scenario: &Scenario) -> Result<()> {
    let shape = uam_faults::RunShape {
        airframe: &airframe.name,
        joints: airframe.arm.joints.len(),
        scenario: &scenario.name,
        duration_s: scenario.sim.duration_s,
    };
    for f in faults {
        f.check(&shape)?;
    }
    Ok(())
}

/// File name of a run's MAVLink 2 signing key, in the run folder.
pub const SIGNING_KEY_FILE: &str = "mavlink.key";

/// Writes a fresh random 32-byte MAVLink 2 signing key (from the kernel's
/// random source) to `dir/mavlink.key`, mode 0600, and returns its path.
pub fn signing_key(dir: &Path) -> Result<PathBuf> {
    use std::io::{Read, Write};
    use std::os::unix::fs::OpenOptionsExt;
    let mut key = [0u8; 32];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut r| r.read_exact(&mut key))
        .context("reading /dev/urandom for the MAVLink signing key")?;
    let path = dir.join(SIGNING_KEY_FILE);
    let _ = std::fs::remove_file(&path);
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&path)
        .with_context(|| format!("creating {}", path.display()))?;
    f.write_all(&key)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// A sortable local-time-free stamp for run folder names.
pub(crate) fn chrono_like_stamp() -> String {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (s / 86_400, s % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// The services `uam sitl` starts after the simulator, in start order:
/// `uam-mocap` first when the simulator serves its mocap.
pub fn services_for(mocap: MocapServe) -> Vec<&'static str> {
    let mocap = (mocap != MocapServe::Direct).then_some(MOCAP_SERVICE);
    mocap.into_iter().chain(SERVICES).collect()
}

/// The health-topic name of a service binary (`uam-arm-driver` →
/// `arm-driver`).
fn health_name(service: &str) -> &str {
    service.trim_start_matches("uam-")
}

/// `uam-mocap`'s arguments for the simulator's mocap server: the airframe
/// keys of its `[mocap]` table, and the scenario's mocap latency (sim ms)
/// as the wall-clock latency it undoes (it scales it by the sim speed).
pub fn mocap_args(
    m: &uam_simulator::MocapEndpoint,
    latency_sim_ms: f64,
    speed: f64,
) -> Vec<String> {
    let port_key = match m.kind {
        MocapServe::Natnet => "mocap.command_port",
        MocapServe::Direct | MocapServe::Vrpn => "mocap.port",
    };
    [
        format!("mocap.kind={}", m.kind.name()),
        "mocap.host=127.0.0.1".to_string(),
        format!("{port_key}={}", m.port),
        format!("mocap.body={}", m.body),
        format!("mocap.target={}", m.target),
        format!("mocap.up_axis={}", m.up_axis),
        format!("mocap.latency_ms={:?}", latency_sim_ms / speed),
    ]
    .into_iter()
    .flat_map(|kv| ["--set".to_string(), kv])
    .collect()
}

#[allow(clippy::too_many_arguments)]
fn run_stack(
    exes: &[PathBuf],
    services: &[&str],
    prefix: &str,
    airframe: &Path,
    scenario_path: &Path,
    out: &Path,
    scenario: &Scenario,
    speed: f64,
    quiet: bool,
    faults: &[FaultSpec],
    mocap: MocapServe,
    gcs: Option<&str>,
) -> Result<RunOutcome> {
    let common = CommonArgs {
        ipc_prefix: prefix.to_string(),
        ..Default::default()
    };
    let af = Airframe::load(airframe, &[])?;
    let mut rt = Runtime::new("sitl", NodeId::Tool, &common, &af)?;
    // The launcher, its recorder and the processes it starts run on the
    // CPUs the control path leaves (`runtime.cpus`) until the run ends; the
    // services then move to theirs.
    let _cpus = uam_runtime::AffinityGuard::set(&uam_runtime::other_cpus(&af.runtime.cpus))?;
    let taps = uam_recorder::taps::taps(rt.ipc(), &uam_recorder::taps::all_topics())?;
    let clock_sub = rt.ipc().subscriber(&topics::SIM_CLOCK)?;
    let mut writer = recording_writer(out, &af, scenario, scenario_path, prefix, speed)?;
    let sock_dir = std::env::temp_dir().join(format!("uam-{prefix}"));
    let mut kids = Children::new(&sock_dir, &out.join("logs"), Duration::from_secs(3))?;
    let mut schedule = Schedule::new(faults);
    let af_arg = airframe.display().to_string();
    let base = |clock: &str| -> Vec<String> {
        vec![
            "--ipc-prefix".into(),
            prefix.into(),
            "--airframe".into(),
            af_arg.clone(),
            "--clock".into(),
            clock.into(),
        ]
    };
    let mut sim_args = base("monotonic");
    sim_args.extend([
        "--scenario".into(),
        scenario_path.display().to_string(),
        "--speed".into(),
        speed.to_string(),
        "--wait-for".into(),
        services
            .iter()
            .filter(|s| **s != ZENOH_SERVICE)
            .map(|s| health_name(s))
            .collect::<Vec<_>>()
            .join(","),
        "--mocap".into(),
        mocap.name().into(),
    ]);
    for f in schedule.simulator_faults() {
        sim_args.extend(["--fault".into(), f.to_string()]);
    }
    if let Some(g) = gcs {
        sim_args.extend(["--gcs".into(), g.to_string()]);
    }
    // A fresh MAVLink 2 signing key for this run: the emulated autopilot
    // and the bridge sign with it, as PX4 and the companion do on a vehicle.
    let key_file = std::path::absolute(signing_key(out)?)?;
    sim_args.extend(["--signing-key".into(), key_file.display().to_string()]);
    kids.spawn("uam-simulator", &exes[0], &sim_args)?;
    kids.wait_ready(&["uam-simulator"], true, Duration::from_secs(15))?;
    let status = kids
        .get("uam-simulator")
        .and_then(|c| c.status.clone())
        .unwrap_or_default();
    let uam_simulator::Endpoints {
        servo_device: device,
        mavlink_url: url,
        mocap: served,
    } = uam_simulator::Endpoints::from_status(&status)
        .context("the simulator did not report its endpoints")?;
    let mocap_set = match (mocap, served) {
        (MocapServe::Direct, _) => Vec::new(),
        (_, Some(m)) if m.kind == mocap => mocap_args(&m, scenario.sim.mocap.latency_ms, speed),
        (_, m) => bail!(
            "the simulator was asked to serve its mocap over {} but reports {m:?}",
            mocap.name()
        ),
    };
    // The services' runtime directory, as systemd's `RuntimeDirectory=uam`
    // gives them /run/uam: it outlives their restarts within the run.
    let runtime_dir = out.join("runtime");
    std::fs::create_dir_all(&runtime_dir)
        .with_context(|| format!("creating {}", runtime_dir.display()))?;
    let env = vec![(
        "RUNTIME_DIRECTORY".to_string(),
        std::path::absolute(&runtime_dir)?.display().to_string(),
    )];
    let mut sup = Supervisor::new(kids);
    for (i, name) in services.iter().enumerate() {
        let mut args = base("sim");
        match *name {
            MOCAP_SERVICE => args.extend(mocap_set.iter().cloned()),
            "uam-planner" => {
                args.extend(["--scenario".into(), scenario_path.display().to_string()])
            }
            "uam-arm-driver" => args.extend(["--set".into(), format!("arm.bus.device={device}")]),
            "uam-mavlink-bridge" => args.extend([
                "--set".into(),
                format!("mavlink.url={url}"),
                "--set".into(),
                format!("mavlink.signing_key_file={}", key_file.display()),
            ]),
            _ => {}
        }
        sup.spawn_service(name, &exes[i + 1], &args, &env, Policy::shipped(name)?)?;
    }
    sup.children()
        .wait_ready(services, false, Duration::from_secs(15))?;
    if !quiet {
        crate::say!(
            "uam sitl: all {} processes ready; logs in {}",
            services.len() + 1,
            out.join("logs").display()
        );
    }
    let mut live = Live::default();
    let mut progress = Progress {
        tty: std::io::stdout().is_terminal(),
        last: Instant::now(),
        quiet,
    };
    let mut ended = Ended::Interrupted;
    let mut death = None;
    let waited: Vec<usize> = (0..taps.len())
        .filter(|&i| taps[i].input().is_some())
        .collect();
    let sampled: Vec<usize> = (0..taps.len())
        .filter(|&i| taps[i].input().is_none())
        .collect();
    let inputs: Vec<&dyn Input> = waited.iter().filter_map(|&i| taps[i].input()).collect();
    // Fast enough to apply a fault within a few sim milliseconds at 10x.
    let mut timers = [Timer::hz(200.0)];
    let mut sim_s = 0.0;
    let mut real_time = false;
    let mut cpu = CpuMeter::default();
    let mut cpu_every = Instant::now();
    let procs = |sup: &mut Supervisor| -> Vec<(String, u32)> {
        let kids = sup.children();
        std::iter::once("uam-simulator")
            .chain(services.iter().copied())
            .filter_map(|n| kids.pid(n).map(|p| (n.to_string(), p)))
            .chain([(cpu::LAUNCHER.to_string(), std::process::id())])
            .collect()
    };
    rt.run(&inputs, &mut timers, |_, ev| {
        match ev {
            Event::Input(i) => record(taps[waited[i]].as_ref(), &mut writer, &mut live),
            Event::Timer(_) => {
                for &i in &sampled {
                    record(taps[i].as_ref(), &mut writer, &mut live);
                }
                if let Some(c) = clock_sub.latest() {
                    sim_s = c.msg.sim_ns as f64 * 1e-9;
                }
                if !cpu.started() && sim_s >= cpu::STEADY_FROM_S {
                    cpu.start(&procs(&mut sup));
                }
                if cpu_every.elapsed() >= Duration::from_secs(1) {
                    cpu_every = Instant::now();
                    cpu.sample(&procs(&mut sup));
                }
                for act in schedule.due(sim_s) {
                    let (name, what) = match act {
                        Action::Kill(s) => (s.process(), "SIGKILL"),
                        Action::Term(s) => (s.process(), "SIGTERM"),
                        Action::Restart(s) => (s.process(), "SIGTERM, to start it again"),
                        Action::Stop(s) => (s.process(), "SIGSTOP"),
                        Action::Continue(s) => (s.process(), "SIGCONT"),
                    };
                    let done = match act {
                        Action::Kill(_) => sup.signal(name, Signal::SIGKILL),
                        Action::Term(_) => sup.signal(name, Signal::SIGTERM),
                        Action::Restart(_) => sup.request_restart(name),
                        Action::Stop(_) => sup.signal(name, Signal::SIGSTOP),
                        Action::Continue(_) => sup.signal(name, Signal::SIGCONT),
                    };
                    progress.event(&format!(
                        "fault at {sim_s:.2} s: {what} to {name}{}",
                        if done {
                            ""
                        } else {
                            " (not running: nothing sent)"
                        }
                    ));
                }
                let tick = sup.tick(sim_s);
                // Real time while a service is down: its start takes wall
                // time, which must not be multiplied by the speed factor.
                let down = sup.any_down();
                if down != real_time {
                    real_time = down;
                    let sig = if down {
                        uam_simulator::pace::real_time_signal()
                    } else {
                        uam_simulator::pace::run_speed_signal()
                    };
                    if let Some(pid) = sup.children().pid("uam-simulator") {
                        // SAFETY: kill(2) with a live child's pid and a valid signal number.
                        unsafe { libc::kill(pid as i32, sig) };
                    }
                }
                for e in sup.take_events() {
                    progress.event(&e);
                }
                progress.show(&live, scenario.sim.duration_s, &sup.restarts());
                if let Some(st) = sup.children().exited("uam-simulator")
                    && st.success()
                {
                    ended = Ended::COMPLETED;
                    return Flow::Stop;
                }
                if let Err(d) = tick {
                    ended = Ended::ChildDied {
                        name: d.name.clone(),
                        what: d.what.clone(),
                    };
                    death = Some(d);
                    return Flow::Stop;
                }
            }
        }
        Flow::Continue
    })?;
    let cpu = cpu.finish(&procs(&mut sup));
    // Take what is still in flight.
    for t in &taps {
        record(t.as_ref(), &mut writer, &mut live);
    }
    progress.done();
    let path = out.join(files::RECORDING);
    let stats = writer
        .close()
        .with_context(|| format!("recording {}", path.display()))?;
    if stats.missing() > 0 {
        progress.event(&format!(
            "{} messages did not reach the recording",
            stats.missing()
        ));
    }
    // The report is computed from the file, as `uam report` does.
    let rec = uam_record::mcap::read_mcap(&path)?;
    let bad = sup.children().stop_all(Duration::from_secs(5));
    if death.is_none() && !bad.is_empty() && ended.completed() {
        ended = Ended::Completed { on_stop: bad };
    }
    Ok(RunOutcome {
        recording: rec,
        ended,
        death,
        injections: schedule.injections(),
        restarts: sup.restarts(),
        restart_log: sup.records().to_vec(),
        cpu,
    })
}

/// The recorder of a run: every topic into the run folder's one
/// `recording.mcap`, with the run's metadata and configuration files.
fn recording_writer(
    out: &Path,
    airframe: &Airframe,
    scenario: &Scenario,
    scenario_path: &Path,
    prefix: &str,
    speed: f64,
) -> Result<Writer> {
    let mut meta = uam_recorder::service::run_meta(airframe, "uam sitl");
    meta.run.insert("ipc_prefix".into(), prefix.to_string());
    meta.run.insert("speed".into(), speed.to_string());
    meta.run
        .insert("mode".into(), airframe.planner.mode.name().into());
    if let Ok(text) = std::fs::read_to_string(scenario_path) {
        meta.records.insert(
            "uam.scenario".into(),
            std::collections::BTreeMap::from([("toml".to_string(), text)]),
        );
    }
    let settings = uam_recorder::Settings {
        target: uam_recorder::Target::File(out.join(files::RECORDING)),
        compression: uam_config::RecorderCompression::Zstd,
        chunk_ns: (airframe.recorder.chunk_ms * 1e6) as u64,
        chunk_bytes: 4 << 20,
        // A run folder is small: only a nearly full disk stops it.
        min_free_bytes: 16_000_000,
    };
    let clock = uam_recorder::ClockMap::now();
    let tolerance = scenario.mission.phases.grasp_tolerance_m;
    let view = uam_recorder::view::View::new(airframe, clock, Some(tolerance));
    Writer::spawn(settings, meta, clock, Some(view)).context("starting the recorder")
}

/// What `uam launch` starts, in start order: the vehicle's whole set, as
/// `uam.target` has it (the recorder first, as its unit is ordered
/// `Before=` the others; then the mocap client and the four services).
pub const LAUNCH_SERVICES: [&str; 6] = [
    "uam-recorder",
    MOCAP_SERVICE,
    "uam-estimator",
    "uam-planner",
    "uam-arm-driver",
    "uam-mavlink-bridge",
];

/// Runs `uam launch`: the vehicle's whole set ([`LAUNCH_SERVICES`]), each
/// under its unit's policy, until Ctrl-C (or SIGTERM). A unit given up on
/// (its start limit hit, or an exit its unit keeps down, such as
/// `uam-mocap`'s status 2 for `mocap.kind = "none"`) is reported and left
/// down while the others go on, as systemd does with `uam.target`; the
/// launch ends, with an error, only once no service is left.
pub fn launch(a: LaunchArgs) -> Result<()> {
    let airframe = load_airframe(&a.airframe, &a.set)?;
    let exes = binaries::resolve(&binaries::source()?, &LAUNCH_SERVICES, false)?;
    std::fs::create_dir_all(&a.logs)?;
    let af_path = a.logs.join("airframe.toml");
    std::fs::write(&af_path, toml::to_string(&airframe)?)?;
    let common = CommonArgs {
        ipc_prefix: a.ipc_prefix.clone(),
        ..Default::default()
    };
    let mut rt = Runtime::new("launch", NodeId::Tool, &common, &airframe)?;
    let sock_dir = std::env::temp_dir().join(format!("uam-launch-{}", std::process::id()));
    let kids = Children::new(&sock_dir, &a.logs, Duration::from_secs(3))?;
    let mut sup = Supervisor::new(kids).with_give_up(crate::supervise::GiveUp::KeepOthers);
    for (name, exe) in LAUNCH_SERVICES.iter().zip(&exes) {
        let args = vec![
            "--ipc-prefix".into(),
            a.ipc_prefix.clone(),
            "--airframe".into(),
            af_path.display().to_string(),
        ];
        sup.spawn_service(name, exe, &args, &[], Policy::shipped(name)?)?;
    }
    // Every service READY=1, or given up on (reported), within 15 s.
    let start = Instant::now();
    loop {
        if let Err(d) = sup.tick(0.0) {
            sup.children().stop_all(Duration::from_secs(5));
            bail!("{d}");
        }
        for e in sup.take_events() {
            crate::say!("uam launch: {e}");
        }
        let names: Vec<String> = sup.supervised().into_iter().map(String::from).collect();
        let pending: Vec<String> = names
            .into_iter()
            .filter(|n| !sup_ready(&mut sup, n))
            .collect();
        if pending.is_empty() {
            break;
        }
        if start.elapsed() > Duration::from_secs(15) {
            sup.children().stop_all(Duration::from_secs(5));
            bail!("{} did not report READY=1 within 15 s", pending.join(", "));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let names: Vec<String> = sup.supervised().into_iter().map(String::from).collect();
    let ready: Vec<String> = names
        .iter()
        .map(|n| format!("{n} (pid {})", sup.children().pid(n).unwrap_or(0)))
        .collect();
    crate::say!(
        "uam launch: {} ready (IPC prefix `{}`); Ctrl-C stops them; logs in {}",
        ready.join(", "),
        a.ipc_prefix,
        a.logs.display()
    );
    let mut death = None;
    let mut timers = [Timer::hz(20.0)];
    rt.run(&[], &mut timers, |_, _| {
        let tick = sup.tick(0.0);
        for e in sup.take_events() {
            crate::say!("uam launch: {e}");
        }
        match tick {
            Err(d) => {
                death = Some(d.to_string());
                Flow::Stop
            }
            Ok(()) if sup.supervised().is_empty() => {
                death = Some("every service failed for good".to_string());
                Flow::Stop
            }
            Ok(()) => Flow::Continue,
        }
    })?;
    let failed: Vec<String> = sup.failed().iter().map(|d| d.name.clone()).collect();
    let bad: Vec<String> = sup
        .children()
        .stop_all(Duration::from_secs(5))
        .into_iter()
        .filter(|b| !failed.iter().any(|f| b.starts_with(f.as_str())))
        .collect();
    if let Some(d) = death {
        bail!("{d}");
    }
    if !failed.is_empty() {
        crate::say!("uam launch: failed for good: {}", failed.join(", "));
    }
    if !bad.is_empty() {
        bail!("on stop: {}", bad.join(", "));
    }
    Ok(())
}

/// True once `name`'s current process has sent READY=1.
fn sup_ready(sup: &mut Supervisor, name: &str) -> bool {
    let kids = sup.children();
    kids.pid(name).is_some() && kids.get(name).is_some_and(|c| c.ready)
}

/// Writes the run's outputs into its folder and prints a summary.
fn write_outputs(
    out: &Path,
    rec: &Recording,
    airframe: &Airframe,
    scenario: &Scenario,
    info: &RunInfo,
    print: bool,
) -> Result<uam_report::report::Report> {
    let r = uam_report::outputs::write_derived(out, rec, airframe, scenario, info)?;
    if print {
        let opt_mm = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.1} mm", v * 1e3));
        crate::say!(
            "uam sitl: {} after {:.1} s sim, {} messages recorded",
            info.ended,
            info.sim_time_s,
            rec.len()
        );
        crate::say!(
            "  grasped {}  at {}  EE error at grasp {}",
            r.grasped,
            r.grasp_time_s
                .map_or("-".to_string(), |t| format!("{t:.2} s")),
            opt_mm(r.ee_error_at_grasp_m)
        );
        crate::say!(
            "  CoG shift at motion start {}, while moving p50 {:.1} mm max {:.1} mm  velocity-bound violations {}  chatter flips {}  joint-limit excess {:.4} rad",
            opt_mm(r.cog_shift_at_motion_start_m),
            r.cog_shift_while_moving_m.p50 * 1e3,
            r.cog_shift_while_moving_m.max * 1e3,
            r.velocity_bound_violations,
            r.chatter_flips,
            r.joint_limit_max_excess_rad
        );
        crate::say!(
            "  HQP solve p50 {:.1} µs p99 {:.1} µs  end to end p50 {:.0} µs p99 {:.0} µs  messages lost {}",
            r.hqp_solve_us.p50,
            r.hqp_solve_us.p99,
            r.end_to_end_us.p50,
            r.end_to_end_us.p99,
            r.messages_lost
        );
        if r.cpu_window_s > 0.0 {
            let per: Vec<String> = r
                .cpu_percent
                .iter()
                .map(|(n, p)| format!("{} {p:.1}", n.trim_start_matches("uam-")))
                .collect();
            crate::say!(
                "  CPU (% of one core over {:.0} s) stack {:.1}, all {:.1}: {}",
                r.cpu_window_s,
                r.cpu_percent_stack,
                r.cpu_percent_all,
                per.join(", ")
            );
        }
        let realtime: Vec<String> = r
            .scheduler
            .iter()
            .filter(|(_, s)| s.as_str() != "SCHED_OTHER")
            .map(|(n, s)| format!("{} {s}", n.trim_start_matches("uam-")))
            .collect();
        if !realtime.is_empty() {
            crate::say!("  scheduling: {}", realtime.join(", "));
        }
        crate::say!("  run folder {}", out.display());
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uam_mocap_starts_first_and_is_configured_for_the_simulators_server() {
        assert_eq!(services_for(MocapServe::Direct), SERVICES.to_vec());
        let s = services_for(MocapServe::Natnet);
        assert_eq!(s[0], MOCAP_SERVICE);
        assert_eq!(&s[1..], &SERVICES[..]);
        let m = uam_simulator::MocapEndpoint {
            kind: MocapServe::Natnet,
            port: 40123,
            body: "uam".into(),
            target: "target".into(),
            up_axis: "y".into(),
        };
        let args = mocap_args(&m, 8.0, 4.0);
        let sets: Vec<&str> = args
            .chunks(2)
            .map(|kv| {
                assert_eq!(kv[0], "--set");
                kv[1].as_str()
            })
            .collect();
        assert_eq!(
            sets,
            [
                "mocap.kind=natnet",
                "mocap.host=127.0.0.1",
                "mocap.command_port=40123",
                "mocap.body=uam",
                "mocap.target=target",
                "mocap.up_axis=y",
                "mocap.latency_ms=2.0",
            ]
        );
        // The airframe takes them as uam-mocap will.
        let a = Airframe::paper_with(&args.iter().skip(1).step_by(2).cloned().collect::<Vec<_>>())
            .unwrap();
        assert_eq!(a.mocap.kind, uam_config::MocapKind::Natnet);
        assert_eq!(a.mocap.command_port, 40123);
        assert_eq!(a.mocap.up_axis, uam_config::MocapUpAxis::Y);
        assert_eq!(a.mocap.latency_ms, 2.0);
        let v = mocap_args(
            &uam_simulator::MocapEndpoint {
                kind: MocapServe::Vrpn,
                up_axis: "z".into(),
                ..m
            },
            0.0,
            8.0,
        );
        assert!(v.contains(&"mocap.port=40123".to_string()), "{v:?}");
        let a = Airframe::paper_with(&v.iter().skip(1).step_by(2).cloned().collect::<Vec<_>>())
            .unwrap();
        assert_eq!(a.mocap.kind, uam_config::MocapKind::Vrpn);
        assert_eq!(a.mocap.port, 40123);
    }
}
