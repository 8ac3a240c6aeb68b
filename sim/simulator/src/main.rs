//! `uam-simulator`: the loopback plant of SITL (see the crate docs).

use anyhow::{Context, Result, bail};
use clap::Parser;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::sync::atomic::{AtomicU64, Ordering};
use uam_config::bus as buscfg;
use uam_config::{BusKind, Scenario};
use uam_faults::{Body, Fault, FaultSpec};
use uam_mavlink_link::{LinkConfig, Px4Mode};
use uam_mocap_server::natnet::{NatNetServer, NatNetServerConfig};
use uam_mocap_server::vrpn::VrpnServer;
use uam_msgs::{FlightMode, MocapPose, NodeId, ServiceState, SimClock, SimTruth, topics};
use uam_px4_emu::PilotAction;
use uam_px4_emu::{EmulatedAutopilot, EmulatorConfig, PlantState};
use uam_runtime::{CommonArgs, Flow, Runtime, Timer, mono_ns, trace};
use uam_servo_bus::{GripperReading, JointMapping};
use uam_servo_emu::{
    AkEmuConfig, Clock as EmuClock, DynamixelEmuConfig, EmulatedAkMotors, EmulatedDynamixelBus,
    Faults,
};
use uam_simulator::faults::{Event, FaultSchedule};
use uam_simulator::pace::{self, Pace};
use uam_simulator::pilot::PilotScript;
use uam_simulator::{
    Endpoints, JawReport, MOCAP_BODY_NAME, MOCAP_TARGET_NAME, Mocap, MocapEndpoint, MocapSample,
    MocapServe, Plant, VelocityCommand, served_body,
};

#[derive(Parser, Debug)]
#[command(
    name = "uam-simulator",
    version,
    about = "Loopback simulator of the UAM flight stack (SITL)"
)]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
    /// Scenario file (default: the shipped grasp-moving-target scenario).
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Sim seconds per wall second.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Hold the sim clock at 0 until every named service reports healthy
    /// (comma separated, e.g. estimator,planner,arm-driver,mavlink-bridge).
    #[arg(long, value_delimiter = ',')]
    wait_for: Vec<String>,
    /// Inject a fault at a sim time (repeatable), e.g. `mocap-dropout:body@14+0.5`,
    /// `servo-silent:q2@14+1`, `servo-reboot:q3@14`, `mavlink-cut@14+3`,
    /// `pilot-override@14`, `pilot-offboard@20`, `autopilot-failsafe@14`.
    /// Process faults (kill, term, stop) are the launcher's.
    #[arg(long = "fault", value_name = "SPEC")]
    faults: Vec<FaultSpec>,
    /// Motion capture: `direct` publishes `mocap/body` and `mocap/target`;
    /// `vrpn` and `natnet` serve the same frames on 127.0.0.1 (an ephemeral
    /// port, reported in the STATUS JSON) for `uam-mocap` to read.
    #[arg(long, value_enum, default_value_t = MocapServe::Direct)]
    mocap: MocapServe,
    /// Also send the emulated autopilot's MAVLink to a ground station at
    /// `udp:HOST:PORT` (QGroundControl listens on `udp:127.0.0.1:14550`).
    #[arg(long, value_name = "udp:HOST:PORT", value_parser = uam_simulator::gcs_link_url)]
    gcs: Option<String>,
    /// MAVLink 2 signing key file (32 raw bytes or 64 hex digits, mode
    /// 0600) of the emulated autopilot's companion port, as PX4 keeps it on
    /// its SD card: it signs what it sends there and drops unsigned or
    /// wrongly signed frames, as PX4 does. Without it the port is unsigned.
    /// The ground-station link (`--gcs`) stays unsigned.
    #[arg(long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
}

/// The simulator's mocap server (`--mocap vrpn|natnet`).
enum MocapServer {
    Vrpn(VrpnServer),
    NatNet(NatNetServer),
}

impl MocapServer {
    /// Starts the server of `kind` on `port` (0: an ephemeral one).
    fn start(kind: MocapServe, port: u16) -> Result<Option<Self>> {
        let names = [MOCAP_BODY_NAME, MOCAP_TARGET_NAME];
        Ok(match kind {
            MocapServe::Direct => None,
            MocapServe::Vrpn => Some(MocapServer::Vrpn(
                VrpnServer::bind(port, names).context("starting the VRPN server")?,
            )),
            MocapServe::Natnet => Some(MocapServer::NatNet(
                NatNetServer::bind(NatNetServerConfig {
                    command_port: port,
                    bodies: names.map(String::from).to_vec(),
                    // The frames leave after the scenario's latency (sim
                    // time) already: the server adds none of its own.
                    system_latency: std::time::Duration::ZERO,
                    ..Default::default()
                })
                .context("starting the NatNet server")?,
            )),
        })
    }

    fn port(&self) -> u16 {
        match self {
            MocapServer::Vrpn(s) => s.port(),
            MocapServer::NatNet(s) => s.command_port(),
        }
    }

    /// Sends one frame; an error is described (NatNet's send can fail).
    fn publish(&self, bodies: &[uam_mocap_server::ServedBody]) -> Result<(), String> {
        match self {
            MocapServer::Vrpn(s) => {
                s.publish(bodies);
                Ok(())
            }
            MocapServer::NatNet(s) => s.publish(bodies).map_err(|e| e.to_string()),
        }
    }
}

enum Servos {
    Dynamixel(EmulatedDynamixelBus),
    Ak(EmulatedAkMotors),
}

impl Servos {
    fn device(&self) -> &str {
        match self {
            Servos::Dynamixel(b) => b.device_path(),
            Servos::Ak(b) => b.device_path(),
        }
    }
    fn step(&self, dt: f64) {
        match self {
            Servos::Dynamixel(b) => b.step(dt),
            Servos::Ak(b) => b.step(dt),
        }
    }
    fn positions(&self) -> Vec<f64> {
        match self {
            Servos::Dynamixel(b) => b.positions(),
            Servos::Ak(b) => b.positions(),
        }
    }
    fn goals(&self) -> Vec<f64> {
        match self {
            Servos::Dynamixel(b) => b.goals(),
            Servos::Ak(b) => b.goals(),
        }
    }
    /// Dynamixel: Torque Enable; AK: in MIT mode.
    fn torque(&self) -> Vec<bool> {
        match self {
            Servos::Dynamixel(b) => b.torque_enabled(),
            Servos::Ak(b) => b.motor_mode(),
        }
    }
    fn set_silent(&self, id: u8, silent: bool) {
        let f = if silent {
            Faults::silent()
        } else {
            Faults::none()
        };
        match self {
            Servos::Dynamixel(b) => b.set_fault(id, f),
            Servos::Ak(b) => b.set_fault(id, f),
        }
    }
    /// Tells the emulated gripper servo `id` whether an object is between
    /// its jaws (where they stop), and reads back what it reports.
    fn gripper(&self, id: u8, index: usize, block: Option<Option<f64>>) -> GripperReading {
        let Servos::Dynamixel(b) = self else {
            return GripperReading::default();
        };
        if let Some(at) = block {
            b.set_jaw_block(id, at);
        }
        GripperReading {
            position_rad: b.positions().get(index).copied().unwrap_or(f64::NAN),
            velocity_radps: b.velocities().get(index).copied().unwrap_or(f64::NAN),
            current_ma: b.current_ma(id).unwrap_or(0.0),
            ok: true,
        }
    }
    /// A brown-out: Dynamixel RAM back to its initial values (torque off),
    /// AK out of MIT mode.
    fn reboot(&self, id: u8) {
        match self {
            Servos::Dynamixel(b) => b.reboot(id),
            Servos::Ak(b) => b.reset(id),
        }
    }
}

/// What an injected fault does when its time comes, for the journal.
fn apply(
    ev: &Event,
    t_ns: u64,
    servos: &Servos,
    map: &[JointMapping],
    ap: &uam_px4_emu::AutopilotHandle,
    pilot: &mut PilotScript,
) {
    let spec = ev.spec();
    let what = match (ev, spec.fault) {
        (Event::Begin(_), Fault::MocapDropout { body, duration_s }) => {
            format!("{} frames untracked for {duration_s} s", body.name())
        }
        (Event::End(_), Fault::MocapDropout { body, .. }) => {
            format!("{} tracked again", body.name())
        }
        (Event::Begin(_), Fault::ServoSilent { joint, duration_s }) => {
            format!("servo of q{joint} silent for {duration_s} s")
        }
        (Event::End(_), Fault::ServoSilent { joint, .. }) => {
            format!("servo of q{joint} answers again")
        }
        (Event::Begin(_), Fault::ServoReboot { joint }) => {
            if let Some(m) = map.get(usize::from(joint) - 1) {
                servos.reboot(m.servo_id);
            }
            format!("servo of q{joint} browns out and reboots (torque off)")
        }
        (Event::End(_), Fault::ServoReboot { joint }) => {
            format!("servo of q{joint} answers again after its reboot, torque off")
        }
        (Event::Begin(_), Fault::MavlinkCut { duration_s }) => {
            format!("MAVLink cut both ways for {duration_s} s")
        }
        (Event::End(_), Fault::MavlinkCut { .. }) => "MAVLink restored".into(),
        (Event::Begin(_), Fault::MocapRestart { duration_s }) => {
            format!("the mocap server goes away for {duration_s} s")
        }
        (Event::End(_), Fault::MocapRestart { .. }) => "the mocap server is back".into(),
        (_, Fault::PilotOverride) => {
            pilot.switch(t_ns, PilotAction::SetMode(Px4Mode::Position));
            "the pilot switches to POSCTL".into()
        }
        (_, Fault::PilotOffboard) => {
            pilot.switch(t_ns, PilotAction::SetMode(Px4Mode::Offboard));
            "the pilot switches back to OFFBOARD".into()
        }
        (_, Fault::AutopilotFailsafe) => {
            ap.failsafe();
            "the autopilot fails safe to Hold".into()
        }
        (_, f) => format!("{} is not the simulator's", f.keyword()),
    };
    tracing::info!("fault `{spec}` at {:.3} s: {what}", t_ns as f64 * 1e-9);
}

/// Where the object stops the jaws of a gripper servo, as a share of their
/// travel from open to closed.
const OBJECT_JAW_SHARE: f64 = 0.5;

fn start_servos(a: &uam_config::Airframe, s: &Scenario, map: &[JointMapping]) -> Result<Servos> {
    let ids: Vec<u8> = map.iter().map(|m| m.servo_id).collect();
    let initial: Vec<f64> = map
        .iter()
        .zip(&s.sim.initial.q_rad)
        .map(|(m, q)| m.joint_to_servo(*q))
        .collect();
    Ok(match a.arm.bus.kind {
        BusKind::Dynamixel => Servos::Dynamixel(EmulatedDynamixelBus::spawn(DynamixelEmuConfig {
            // The gripper servo after the joints, its jaws open.
            ids: ids
                .into_iter()
                .chain(buscfg::gripper_config(a).map(|g| g.servo_id))
                .collect(),
            initial_positions_rad: initial
                .into_iter()
                .chain(buscfg::gripper_config(a).map(|g| g.open_rad))
                .collect(),
            tau_s: s.sim.plant.servo_tau_s,
            max_velocity_radps: s.sim.plant.servo_max_radps,
            ticks: buscfg::tick_scale(&a.arm.bus),
            clock: EmuClock::External,
            ..Default::default()
        })?),
        BusKind::AkSlcan => Servos::Ak(EmulatedAkMotors::spawn(AkEmuConfig {
            ids,
            initial_positions_rad: initial,
            ranges: buscfg::mit_ranges(&a.arm.bus.ak),
            master_id: a.arm.bus.ak.master_id,
            tau_s: s.sim.plant.servo_tau_s,
            max_velocity_radps: s.sim.plant.servo_max_radps,
            clock: EmuClock::External,
            ..Default::default()
        })?),
        BusKind::AkSocketcan => bail!(
            "arm.bus.kind = ak-socketcan: the simulator serves servos on a pty only (use ak-slcan or dynamixel)"
        ),
    })
}

fn flight_mode(m: Px4Mode) -> FlightMode {
    match m {
        Px4Mode::Offboard => FlightMode::Offboard,
        Px4Mode::AutoLoiter => FlightMode::Hold,
        Px4Mode::Position => FlightMode::Position,
        Px4Mode::AutoLand => FlightMode::Land,
        Px4Mode::Manual => FlightMode::Manual,
        _ => FlightMode::Unknown,
    }
}

/// Real time asked for, until the run's speed is asked for again.
static REAL_TIME: AtomicBool = AtomicBool::new(false);

extern "C" fn on_pace_signal(sig: std::ffi::c_int) {
    REAL_TIME.store(sig == pace::real_time_signal(), Ordering::Relaxed);
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    if !(cli.speed.is_finite() && cli.speed > 0.0 && cli.speed <= 100.0) {
        bail!("--speed {}: must be in (0, 100]", cli.speed);
    }
    let airframe = cli.common.load_airframe()?;
    let scenario = match &cli.scenario {
        Some(p) => Scenario::load(p, &[], Some(&airframe))?,
        None => Scenario::paper(Some(&airframe))?,
    };
    let mut common = cli.common.clone();
    common.clock = uam_runtime::ClockMode::Monotonic;
    let map = buscfg::joint_mappings(&airframe);
    let mut schedule = FaultSchedule::new(&cli.faults, map.len())?;
    let mut rt = Runtime::new("simulator", NodeId::Simulator, &common, &airframe)?;
    // The world the control path reacts to: at its priority, on the CPUs
    // the control path leaves (`runtime.cpus`).
    uam_runtime::set_affinity(&uam_runtime::other_cpus(&airframe.runtime.cpus))?;
    uam_runtime::set_realtime(airframe.runtime.rt_priority)?;

    let servos =
        start_servos(&airframe, &scenario, &map).context("starting the emulated servos")?;
    let sim_ns = Arc::new(AtomicU64::new(0));
    let clock = {
        let sim_ns = sim_ns.clone();
        Arc::new(move || sim_ns.load(Ordering::Relaxed))
    };
    let ap_cfg = EmulatorConfig {
        system_id: airframe.mavlink.target_system,
        component_id: airframe.mavlink.target_component,
        ..Default::default()
    };
    let gcs = cli
        .gcs
        .as_ref()
        .map(|url| LinkConfig::new(url, ap_cfg.system_id, ap_cfg.component_id));
    let mut companion = LinkConfig::new("udpin:127.0.0.1:0", ap_cfg.system_id, ap_cfg.component_id);
    if let Some(file) = &cli.signing_key {
        let key = uam_mavlink_link::load_signing_key(file).context("--signing-key")?;
        companion.signing = Some(uam_px4_emu::px4_signing(key));
        tracing::info!(
            "emulated autopilot: companion port signed (key {})",
            file.display()
        );
    }
    let autopilot = EmulatedAutopilot::spawn_with_gcs(&companion, gcs.as_ref(), ap_cfg, clock)
        .context("starting the emulated autopilot")?;
    if let Some(url) = &cli.gcs {
        tracing::info!("emulated autopilot: MAVLink also to the ground station at {url}");
    }
    let ap_port = autopilot
        .local_addr()
        .map(|a| a.port())
        .context("the emulated autopilot has no UDP port")?;
    let ap = autopilot.handle();
    let mut server = MocapServer::start(cli.mocap, 0)?;
    let server_port = server.as_ref().map_or(0, |s| s.port());
    // `mocap-restart`: the server is away (None) while the fault holds.
    let mut server_down = false;
    let endpoints = Endpoints {
        servo_device: servos.device().to_string(),
        mavlink_url: format!("udpout:127.0.0.1:{ap_port}"),
        mocap: server.as_ref().map(|s| MocapEndpoint {
            kind: cli.mocap,
            port: s.port(),
            body: MOCAP_BODY_NAME.into(),
            target: MOCAP_TARGET_NAME.into(),
            up_axis: cli.mocap.up_axis().into(),
        }),
    }
    .to_status();
    println!("{endpoints}");
    let _ = sd_notify::notify(&[sd_notify::NotifyState::Status(&endpoints)]);

    // Served mocap: uam-mocap is the topics' only publisher.
    let mut pubs = match server {
        None => Some((
            rt.ipc().publisher(&topics::MOCAP_BODY)?,
            rt.ipc().publisher(&topics::MOCAP_TARGET)?,
        )),
        Some(_) => None,
    };
    let mut serve_errors: u64 = 0;
    let mut pub_clock = rt.ipc().publisher(&topics::SIM_CLOCK)?;
    let mut pub_truth = rt.ipc().publisher(&topics::SIM_TRUTH)?;
    // The gripper keeps its state until commanded (as a position-held
    // servo gripper does): a restarted arm driver or planner does not move it.
    let gripper_sub = rt.ipc().subscriber(&topics::PLAN_GRIPPER)?;
    let health_subs: Vec<_> = cli
        .wait_for
        .iter()
        .map(|s| rt.ipc().subscriber(&topics::health(s)))
        .collect::<Result<_, _>>()?;
    let mut healthy = vec![false; health_subs.len()];

    let mut plant = Plant::new(&airframe, &scenario);
    // With a gripper servo on the arm's bus the jaws are that servo: the
    // object sits between them at OBJECT_JAW_SHARE of their travel.
    let gripper = buscfg::gripper_config(&airframe);
    let object_at = gripper.map_or(0.0, |g| {
        g.open_rad + OBJECT_JAW_SHARE * (g.closed_rad - g.open_rad)
    });
    let mut jaw_blocked = false;
    if gripper.is_some() {
        plant.use_gripper_servo();
    }
    let mut mocap = Mocap::new(&scenario);
    let step_ns = (scenario.sim.plant.step_s * 1e9).round() as u64;
    let clock_ns = (1e9 / airframe.rates.sim_clock_hz).round() as u64;
    let mocap_ns = (1e9 / airframe.rates.mocap_hz).round() as u64;
    let end_ns = (scenario.sim.duration_s * 1e9) as u64;
    let n = map.len();
    let mut q: Vec<f64> = scenario.sim.initial.q_rad.clone();
    let mut t_ns: u64 = 0;
    let mut started: Option<Pace> = None;
    // Real time while a service starts again, then the run's speed.
    for sig in [pace::real_time_signal(), pace::run_speed_signal()] {
        // SAFETY: the handler only stores to an atomic (async-signal-safe);
        // the sigaction struct is fully initialised before the call.
        let ok = unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_pace_signal as *const () as libc::sighandler_t;
            sa.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut sa.sa_mask);
            libc::sigaction(sig, &sa, std::ptr::null_mut()) == 0
        };
        if !ok {
            bail!(
                "installing the handler of signal {sig}: {}",
                std::io::Error::last_os_error()
            );
        }
    }
    let mut close = false;
    let mut frame: u64 = 0;
    let mut grasp_logged = false;
    let mut pilot = PilotScript::new(&scenario.sim.pilot);
    // The emulated PX4 has a position only on the external vision the
    // bridge forwards from this simulator's mocap: say when it comes and goes.
    let mut position_valid = false;
    let mut silent = vec![false; n];
    let mut cut = false;
    let mut drop_logged = false;

    let publish_clock =
        |p: &mut uam_runtime::Publisher<SimClock>, t: u64, running: bool, speed: f64| {
            let mono = mono_ns();
            let m = SimClock {
                sim_ns: t,
                speed,
                running: running as u64,
                header: uam_msgs::Header {
                    stamp_ns: t,
                    trace: trace::start(0, NodeId::Simulator, mono, mono),
                    ..Default::default()
                },
            };
            let _ = p.publish_quiet(m);
        };

    let gripper_in = rt.attach(&gripper_sub);
    rt.timer(Timer::hz(1000.0));
    rt.ctx().health.detail = "waiting for services".into();
    rt.ctx().health.state = Some(ServiceState::Starting);
    rt.spin(|ctx, ev| {
        if ev.is(gripper_in) {
            while let Some(g) = gripper_sub.receive() {
                close = g.msg.close != 0;
            }
            return Flow::Continue;
        }
        let mono = mono_ns();
        let Some(pace) = started.as_mut() else {
            for (i, s) in health_subs.iter().enumerate() {
                // A service is up once its loop reports anything but
                // Starting or Stopping: before the first mocap frame the
                // estimator rightly says Error (no mocap) and the planner
                // may say why it holds.
                while let Some(h) = s.receive() {
                    healthy[i] |= matches!(
                        ServiceState::from_u64(h.msg.state),
                        ServiceState::Ok | ServiceState::Degraded | ServiceState::Error
                    );
                }
            }
            publish_clock(&mut pub_clock, 0, true, cli.speed);
            if healthy.iter().all(|h| *h) {
                tracing::info!("all services up: sim starts at speed {}", cli.speed);
                started = Some(Pace::new(mono, t_ns, cli.speed));
                ctx.health.state = None;
                ctx.health.detail = "running".into();
            }
            return Flow::Continue;
        };
        let cmd = ap.command();
        for action in pilot.due(t_ns, cmd.armed, cmd.mode) {
            tracing::info!("pilot at {:.2} s: {action:?}", t_ns as f64 * 1e-9);
            ap.pilot(action);
        }
        let speed = if REAL_TIME.load(Ordering::Relaxed) {
            1.0
        } else {
            cli.speed
        };
        if speed != pace.speed() {
            tracing::info!(
                "sim clock at {:.2} s: speed {speed}{}",
                t_ns as f64 * 1e-9,
                if speed == 1.0 {
                    " while a service starts again"
                } else {
                    ""
                }
            );
            pace.set_speed(mono, speed);
        }
        let target = pace.sim_at(mono);
        // Catch up in fixed steps, at most 100 ms of sim time per wake-up.
        let target = target.min(t_ns + 100_000_000);
        let status = ap.status();
        let cmd = status.command;
        if status.position_valid != position_valid {
            position_valid = status.position_valid;
            if position_valid {
                tracing::info!(
                    "autopilot at {:.2} s: position from external vision",
                    t_ns as f64 * 1e-9
                );
            } else {
                tracing::warn!(
                    "autopilot at {:.2} s: no external vision, no position ({} losses so far)",
                    t_ns as f64 * 1e-9,
                    status.stats.position_losses
                );
            }
        }
        let vcmd = VelocityCommand {
            velocity_w_mps: cmd.setpoint.velocity_enu_mps,
            yaw_rate_radps: cmd.setpoint.yaw_rate_radps,
        };
        while t_ns + step_ns <= target {
            servos.step(scenario.sim.plant.step_s);
            let pos = servos.positions();
            for (i, m) in map.iter().enumerate() {
                if let Some(p) = pos.get(i) {
                    q[i] = m.servo_to_joint(*p);
                }
            }
            plant.step(scenario.sim.plant.step_s, &vcmd, &q, close);
            if let Some(g) = &gripper {
                // The object lies between the jaws when the EE is within the
                // grasp tolerance of it and the jaws are wider than it; the
                // emulated servo stops there, and the object is held once
                // the servo reports the hold.
                let r = servos.gripper(g.servo_id, n, None);
                let towards = (g.closed_rad - g.open_rad).signum();
                let wider = (object_at - r.position_rad) * towards > 0.0;
                // Once between them (jaws wider than the object), the
                // object stays between the closing jaws within twice the
                // tolerance.
                let block = plant.holding()
                    || if jaw_blocked {
                        plant.object_between_jaws(&q, 2.0)
                    } else {
                        wider && plant.object_between_jaws(&q, 1.0)
                    };
                let r = if block != jaw_blocked {
                    jaw_blocked = block;
                    tracing::debug!(
                        "object {} the jaws at {:.2} s (jaws at {:.3} rad)",
                        if block { "between" } else { "away from" },
                        plant.t_s,
                        r.position_rad
                    );
                    servos.gripper(g.servo_id, n, Some(block.then_some(object_at)))
                } else {
                    r
                };
                plant.jaws_from_servo(
                    &q,
                    JawReport {
                        held: g.looks_held(&r),
                        shut: (r.position_rad - g.closed_rad).abs() < g.hold_margin_rad,
                        open: (object_at - r.position_rad) * towards > g.hold_margin_rad,
                    },
                );
            }
            t_ns += step_ns;
            sim_ns.store(t_ns, Ordering::Relaxed);
            if !schedule.is_empty() {
                for (i, m) in map.iter().enumerate() {
                    let s = schedule.servo_silent((i + 1) as u8, t_ns);
                    if s != silent[i] {
                        servos.set_silent(m.servo_id, s);
                        silent[i] = s;
                    }
                }
                let c = schedule.link_cut(t_ns);
                if c != cut {
                    ap.set_link_cut(c);
                    cut = c;
                }
                for ev in schedule.due(t_ns) {
                    apply(&ev, t_ns, &servos, &map, &ap, &mut pilot);
                }
            }
            if let (Some(t), false) = (plant.dropped_at_s, drop_logged) {
                drop_logged = true;
                tracing::info!("the object dropped from the opened gripper at {t:.2} s");
            }
            if t_ns % clock_ns < step_ns {
                publish_clock(&mut pub_clock, t_ns, true, speed);
            }
            if t_ns % mocap_ns < step_ns {
                frame += 1;
                let body = if schedule.mocap_tracked(Body::Body, t_ns) {
                    MocapSample {
                        stamp_ns: t_ns,
                        position_w_m: plant.body.position_w_m,
                        rpy_rad: plant.body.rpy_rad(),
                        tracked: true,
                    }
                } else {
                    MocapSample::untracked(t_ns)
                };
                let target = if schedule.mocap_tracked(Body::Target, t_ns) {
                    MocapSample {
                        stamp_ns: t_ns,
                        position_w_m: plant.object_position(&q),
                        rpy_rad: [0.0, 0.0, plant.object_yaw()],
                        tracked: true,
                    }
                } else {
                    MocapSample::untracked(t_ns)
                };
                let down = schedule.mocap_server_down(t_ns);
                if down != server_down && cli.mocap != MocapServe::Direct {
                    server_down = down;
                    if down {
                        server = None;
                        tracing::info!("mocap server stopped at {:.3} s", t_ns as f64 * 1e-9);
                    } else {
                        // Back on the same port, as a restarted mocap PC.
                        match MocapServer::start(cli.mocap, server_port) {
                            Ok(s) => {
                                server = s;
                                tracing::info!(
                                    "mocap server back on port {server_port} at {:.3} s",
                                    t_ns as f64 * 1e-9
                                );
                            }
                            Err(e) => tracing::error!("mocap server not back: {e:#}"),
                        }
                    }
                }
                for (b, t) in mocap.capture(body, target, t_ns) {
                    if down {
                        // Nothing reaches the stack: no server, or (direct)
                        // no frame published.
                        continue;
                    }
                    if let Some(srv) = &server {
                        let frame = [
                            served_body(MOCAP_BODY_NAME, &b, cli.mocap),
                            served_body(MOCAP_TARGET_NAME, &t, cli.mocap),
                        ];
                        if let Err(e) = srv.publish(&frame) {
                            serve_errors += 1;
                            if serve_errors == 1 {
                                tracing::warn!(
                                    "sending a mocap frame: {e} (counting further ones)"
                                );
                            }
                        }
                        continue;
                    }
                    let Some((pub_body, pub_target)) = pubs.as_mut() else {
                        continue;
                    };
                    let mono = mono_ns();
                    for (p, s) in [(pub_body, b), (pub_target, t)] {
                        let m = MocapPose {
                            position_w_m: s.position_w_m,
                            rpy_rad: s.rpy_rad,
                            tracked: u64::from(s.tracked),
                            header: uam_msgs::Header {
                                stamp_ns: s.stamp_ns,
                                trace: trace::start(frame, NodeId::Simulator, mono, mono_ns()),
                                ..Default::default()
                            },
                        };
                        let _ = p.publish(m);
                    }
                }
                let e = plant.ee_position(&q);
                let (grasped, err, t_grasp) = match plant.gripper.closed {
                    Some((t, d, ok)) => (ok, d, (t * 1e9) as u64),
                    None => (false, 0.0, 0),
                };
                if plant.gripper.closed.is_some() && !grasp_logged {
                    grasp_logged = true;
                    tracing::info!(
                        "gripper closed at {:.2} s, EE error {:.1} mm: {}",
                        t_grasp as f64 * 1e-9,
                        err * 1e3,
                        if grasped { "grasped" } else { "missed" }
                    );
                }
                let mut qa = [0.0; uam_msgs::MAX_JOINTS];
                qa[..n].copy_from_slice(&q[..n]);
                let mut goals = [0.0; uam_msgs::MAX_JOINTS];
                for ((g, m), s) in goals.iter_mut().zip(&map).zip(servos.goals()) {
                    *g = m.servo_to_joint(s);
                }
                let torque_mask = servos
                    .torque()
                    .iter()
                    .take(n)
                    .enumerate()
                    .filter(|(_, on)| **on)
                    .fold(0u64, |mask, (i, _)| mask | (1 << i));
                let (wire_ns, wire) = status.wire_setpoint.unwrap_or_default();
                let mono = mono_ns();
                let truth = SimTruth {
                    header: uam_msgs::Header {
                        stamp_ns: t_ns,
                        trace: trace::start(frame, NodeId::Simulator, mono, mono),
                        ..Default::default()
                    },
                    body_position_w_m: plant.body.position_w_m,
                    body_velocity_w_mps: plant.body.velocity_w_mps,
                    body_rpy_rad: plant.body.rpy_rad(),
                    joint_count: n as u64,
                    q_rad: qa,
                    ee_position_w_m: e,
                    target_position_w_m: plant.object_position(&q),
                    cog_shift_m: plant.cog_shift(&q),
                    grasped: grasped as u64,
                    gripper_closed: close as u64,
                    ee_error_at_grasp_m: err,
                    grasp_time_ns: t_grasp,
                    autopilot_mode: flight_mode(cmd.mode) as u64,
                    armed: u64::from(cmd.armed),
                    object_dropped: u64::from(plant.dropped_at_s.is_some()),
                    wire_velocity_w_mps: wire.velocity_enu_mps,
                    wire_yaw_rate_radps: wire.yaw_rate_radps,
                    wire_setpoint_ns: wire_ns,
                    companion_commands: status.stats.mode_commands,
                    servo_goal_rad: goals,
                    servo_torque_mask: torque_mask,
                    mode_announced_ns: status.mode_announced_ns.unwrap_or(0),
                };
                let _ = pub_truth.publish(truth);
            }
        }
        let body = &plant.body;
        let rpy = body.rpy_rad();
        ap.set_plant(PlantState {
            position_enu_m: body.position_w_m,
            velocity_enu_mps: body.velocity_w_mps,
            rpy_rad: rpy,
            body_rates_flu_radps: [0.0, 0.0, body.yaw_rate_radps],
        });
        ctx.health.messages_out = frame;
        ctx.health.counters = uam_msgs::counters::Simulator {
            sim_time_ms: t_ns / 1_000_000,
        }
        .to_slots();
        if t_ns >= end_ns {
            publish_clock(&mut pub_clock, t_ns, false, cli.speed);
            tracing::info!(
                "scenario `{}` ended at {:.2} s",
                scenario.name,
                t_ns as f64 * 1e-9
            );
            return Flow::Stop;
        }
        Flow::Continue
    })?;
    drop(autopilot);
    if serve_errors > 0 {
        tracing::warn!("{serve_errors} mocap frames could not be sent");
    }
    drop(server);
    Ok(())
}
