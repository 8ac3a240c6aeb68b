//! Helpers for the multi-process tests and the bench: the real bridge binary
//! against the emulated autopilot (in this process, with a kinematic plant),
//! and a reference generator child (this test binary again, in child mode).

#![allow(dead_code)]

use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use uam_mavlink_link::LinkConfig;
use uam_msgs::{BodyVelocityRef, NodeId, Topic, topics};
use uam_px4_emu::{AutopilotHandle, EmulatedAutopilot, EmulatorConfig, PlantState, WallClock};
use uam_runtime::{CommonArgs, Flow, Runtime, Timer, mono_ns, trace};

/// The topic on which a test tells the reference generator what to send.
pub fn command_topic() -> Topic<BodyVelocityRef> {
    Topic::owned("test/velocity".into())
}

// Shared with the bench, which uses only part of it.
#[allow(unused_imports)]
pub use uam_test_support::{ChildGuard, unique_prefix, wait_for};

/// The signing key this test process shares between the bridges it starts
/// (`mavlink.signing_key_file`) and the autopilots it plays: a fresh random
/// key in a mode-0600 file of a temporary folder.
pub fn test_key() -> &'static (std::path::PathBuf, [u8; 32]) {
    static KEY: std::sync::OnceLock<(tempfile::TempDir, (std::path::PathBuf, [u8; 32]))> =
        std::sync::OnceLock::new();
    &KEY.get_or_init(|| {
        let dir = tempfile::tempdir().expect("a folder for the signing key");
        let key = uam_test_support::signing_key_file(dir.path(), "mavlink.key");
        (dir, key)
    })
    .1
}

/// `cfg` signing as PX4 does with [`test_key`].
pub fn signed(mut cfg: LinkConfig) -> LinkConfig {
    cfg.signing = Some(uam_px4_emu::px4_signing(test_key().1));
    cfg
}

/// Starts the bridge binary on `prefix`, sending to the autopilot at
/// `ap_port`, with `extra` command-line arguments; it signs with
/// [`test_key`].
pub fn spawn_bridge(exe: &str, prefix: &str, ap_port: u16, extra: &[&str]) -> ChildGuard {
    spawn_bridge_env(exe, prefix, ap_port, extra, &[])
}

/// [`spawn_bridge`] with environment variables (e.g. `RUNTIME_DIRECTORY`).
pub fn spawn_bridge_env(
    exe: &str,
    prefix: &str,
    ap_port: u16,
    extra: &[&str],
    env: &[(&str, &str)],
) -> ChildGuard {
    let mut cmd = Command::new(exe);
    cmd.env_remove("RUNTIME_DIRECTORY");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.args(["--ipc-prefix", prefix, "--set"])
        .arg(format!("mavlink.url=udpout:127.0.0.1:{ap_port}"))
        .arg("--set")
        .arg(format!(
            "mavlink.signing_key_file={}",
            test_key().0.display()
        ))
        .env("RUST_LOG", "warn")
        .env_remove("UAM_CLOCK")
        .env_remove("UAM_AIRFRAME")
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    cmd.args(extra);
    ChildGuard::spawn(&mut cmd).expect("spawn the bridge")
}

/// Spawns this test binary running only the test `entry`, in child mode `mode`.
pub fn spawn_child(entry: &str, mode: &str, prefix: &str, env: &[(&str, &str)]) -> ChildGuard {
    uam_test_support::spawn_test_child(entry, mode, prefix, env).expect("spawn child")
}

/// Child mode `refgen`: publishes `plan/body_velocity` at `UAM_REF_HZ`
/// (100 Hz by default) with the velocity last received on [`command_topic`],
/// stamped now, with a trace that starts here (id = sequence number).
pub fn refgen_main() {
    let args = CommonArgs {
        ipc_prefix: std::env::var("UAM_IPC_PREFIX").unwrap(),
        ..Default::default()
    };
    let hz: f64 = std::env::var("UAM_REF_HZ")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100.0);
    let airframe = uam_config::Airframe::paper();
    let mut rt = Runtime::new("refgen", NodeId::Planner, &args, &airframe).unwrap();
    let cmd = rt.ipc().subscriber(&command_topic()).unwrap();
    let mut out = rt.ipc().publisher(&topics::PLAN_BODY_VELOCITY).unwrap();
    let mut latest = BodyVelocityRef::default();
    let mut seq = 0u64;
    let cmd_in = rt.attach(&cmd);
    let tick = rt.timer(Timer::hz(hz));
    rt.spin(|ctx, ev| {
        if ev.is(cmd_in) {
            // A command with a stamp asks for one reference stamped that
            // far ahead of now (a publisher on a wrong clock); the others
            // set what the generator streams.
            while let Some(r) = cmd.receive() {
                if r.msg.header.stamp_ns > 0 {
                    let mut m = r.msg;
                    m.header.stamp_ns += ctx.now_ns().unwrap_or(0);
                    m.header.trace = trace::start(seq, NodeId::Planner, mono_ns(), mono_ns());
                    seq += 1;
                    out.publish(m).unwrap();
                } else {
                    latest = r.msg;
                }
            }
        } else if ev.is(tick) {
            let mut m = latest;
            m.header.stamp_ns = ctx.now_ns().unwrap_or(0);
            let t = mono_ns();
            m.header.trace = trace::start(seq, NodeId::Planner, t, mono_ns());
            seq += 1;
            out.publish(m).unwrap();
        }
        Flow::Continue
    })
    .unwrap();
}

/// The emulated autopilot on an ephemeral UDP port with a kinematic plant:
/// position and yaw integrate the commanded velocity and yaw rate; roll and
/// pitch stay at fixed values.
pub struct Vehicle {
    pub ap: Option<EmulatedAutopilot>,
    pub handle: AutopilotHandle,
    pub plant: Arc<Mutex<PlantState>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Vehicle {
    /// Starts the autopilot and the plant at `initial`.
    pub fn start(initial: PlantState) -> Self {
        let ap = EmulatedAutopilot::spawn(
            &signed(LinkConfig::new("udpin:127.0.0.1:0", 1, 1)),
            EmulatorConfig::no_ev_needed(),
            Arc::new(WallClock::new()),
        )
        .expect("emulated autopilot");
        let handle = ap.handle();
        handle.set_plant(initial);
        let plant = Arc::new(Mutex::new(initial));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (handle, plant, stop) = (handle.clone(), plant.clone(), stop.clone());
            std::thread::spawn(move || {
                let mut last = Instant::now();
                while !stop.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(2));
                    let dt = last.elapsed().as_secs_f64();
                    last = Instant::now();
                    let sp = handle.command().setpoint;
                    let mut p = plant.lock().unwrap();
                    for i in 0..3 {
                        p.position_enu_m[i] += sp.velocity_enu_mps[i] * dt;
                    }
                    p.velocity_enu_mps = sp.velocity_enu_mps;
                    p.rpy_rad[2] += sp.yaw_rate_radps * dt;
                    p.body_rates_flu_radps = [0.0, 0.0, sp.yaw_rate_radps];
                    handle.set_plant(*p);
                }
            })
        };
        Self {
            ap: Some(ap),
            handle,
            plant,
            stop,
            thread: Some(thread),
        }
    }

    /// The autopilot's UDP port.
    pub fn port(&self) -> u16 {
        self.ap
            .as_ref()
            .and_then(|a| a.local_addr())
            .expect("autopilot address")
            .port()
    }

    /// Plays the pilot: arm switch on, mode switch to OFFBOARD (PX4 refuses
    /// it until the companion streams); call repeatedly until engaged.
    pub fn pilot_engage(&self) {
        use uam_mavlink_link::Px4Mode;
        use uam_px4_emu::PilotAction;
        let c = self.handle.command();
        if !c.armed {
            self.handle.pilot(PilotAction::Arm);
        }
        if c.mode != Px4Mode::Offboard {
            self.handle.pilot(PilotAction::SetMode(Px4Mode::Offboard));
        }
    }

    /// The plant state now.
    pub fn state(&self) -> PlantState {
        *self.plant.lock().unwrap()
    }
}

impl Drop for Vehicle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if let Some(ap) = self.ap.take() {
            ap.stop();
        }
    }
}
