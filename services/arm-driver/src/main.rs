//! `uam-arm-driver`: drives the arm's servo bus from the planner's
//! joint-rate references and publishes the measured joints.
//!
//! A stop holds the servos powered where they are, unless a heartbeat
//! received within 1.5 s says disarmed and PX4's landed state, as fresh,
//! says on the ground, or `--release-on-stop` is given. A lost bus device is reopened with backoff; after
//! `--device-timeout-s` without it the driver exits non-zero.

use anyhow::{Context, bail};
use clap::Parser;
use uam_msgs::{AutopilotState, NodeId, ServiceState, topics};
use uam_runtime::{CommonArgs, Flow, Runtime, Timer};

use uam_arm_driver::reopen::Step;
use uam_arm_driver::{ArmDriver, Backoff, bus_spec, bus_timing, core_config, on_stop};

#[derive(Parser, Debug)]
#[command(version, about = "Arm servo driver of the UAM flight stack")]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
    /// Release the servos (torque off / exit MIT mode) on any stop, armed
    /// or not. For the bench only: in the air this drops the arm.
    #[arg(long)]
    release_on_stop: bool,
    /// Seconds without the bus device (unplugged adapter) before the
    /// driver gives up and exits non-zero, so that systemd restarts it.
    #[arg(long, default_value_t = 5.0)]
    device_timeout_s: f64,
    /// Seconds to keep asking servos that do not answer at start before the
    /// driver exits non-zero (inside the unit's `TimeoutStartSec=10s`).
    #[arg(long, default_value_t = 3.0)]
    start_timeout_s: f64,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    if !(cli.device_timeout_s.is_finite() && cli.device_timeout_s > 0.0) {
        bail!("--device-timeout-s must be positive");
    }
    if !(cli.start_timeout_s.is_finite() && cli.start_timeout_s >= 0.0) {
        bail!("--start-timeout-s must be zero or positive");
    }
    let give_up_ns = (cli.device_timeout_s * 1e9) as u64;
    let airframe = cli.common.load_airframe().context("airframe")?;
    let spec = bus_spec(&airframe).context("arm.bus")?;
    let cfg = core_config(&airframe).context("arm joints")?;
    let (timing, spacing) = bus_timing(&airframe).context("arm.bus")?;
    let device = airframe.arm.bus.device.clone();
    let rate_hz = airframe.arm.bus.rate_hz;
    // Servos that do not answer yet (arm power switched on after the
    // computer, a bus slow to come up) are asked again every 100 ms until
    // the start timeout, which stays inside the unit's TimeoutStartSec.
    let start_deadline =
        std::time::Instant::now() + std::time::Duration::from_secs_f64(cli.start_timeout_s);
    let mut attempts = 0u32;
    let mut driver = loop {
        attempts += 1;
        let bus = uam_servo_bus::open_bus(&spec)
            .with_context(|| format!("cannot open arm bus device {device}"))?;
        match ArmDriver::start(bus, cfg.clone(), rate_hz) {
            Ok(d) => break d,
            Err(e) if std::time::Instant::now() < start_deadline => {
                if attempts == 1 {
                    tracing::warn!("servos on {device} not up yet ({e}); asking again");
                }
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
            Err(e) => {
                return Err(anyhow::Error::new(e).context(format!(
                    "cannot start the servos on {device} ({attempts} attempts in {} s)",
                    cli.start_timeout_s
                )));
            }
        }
    };

    driver.set_write_spacing(spacing);
    let mut rt = Runtime::new("arm-driver", NodeId::ArmDriver, &cli.common, &airframe)?;
    // On the control path: `runtime.cpus` and `runtime.rt_priority` apply.
    uam_runtime::control_path(&airframe.runtime)?;
    let refs = rt.ipc().subscriber(&topics::PLAN_JOINT_VELOCITY)?;
    let gripper = rt.ipc().subscriber(&topics::PLAN_GRIPPER)?;
    let autopilot_sub = rt.ipc().subscriber(&topics::AUTOPILOT_STATE)?;
    let mut joints_out = rt.ipc().publisher(&topics::ARM_JOINT_STATE)?;
    let mut hops_out = rt.ipc().publisher(&topics::TRACE_HOPS)?;
    set_health(rt.ctx(), &driver);
    tracing::info!(
        "arm bus on {device}: goals written on each reference, at most every {:.0} µs (a write takes {:.0} µs on the wire); states read at {rate_hz} Hz ({:.0} µs each)",
        spacing.as_secs_f64() * 1e6,
        timing.write.as_secs_f64() * 1e6,
        timing.read.as_secs_f64() * 1e6
    );

    let mut autopilot: Option<AutopilotState> = None;
    let mut backoff: Option<Backoff> = None;
    let mut gave_up: Option<String> = None;
    let refs_in = rt.attach(&refs);
    let gripper_in = rt.attach(&gripper);
    let autopilot_in = rt.attach(&autopilot_sub);
    let bus_cycle = rt.timer(Timer::hz(rate_hz));
    // The health is built (strings, counters) at the health rate, and at
    // once when its state or flags change: not in every bus cycle.
    let health_tick = rt.timer(Timer::hz(airframe.rates.health_hz));
    let mut health_key = driver.health_key();
    let result = rt.spin(|ctx, ev| {
        if ev.is(refs_in) {
            while let Some(r) = refs.receive() {
                ctx.health.messages_in += 1;
                if let Err(e) = driver.on_reference(&r.msg, r.recv_ns) {
                    tracing::debug!("reference rejected: {e}");
                }
            }
            // The goals go on the bus now, not at the next cycle.
            if let Some(now) = ctx.now_ns()
                && let Some(h) = driver.write_reference(now)
            {
                match hops_out.publish(h) {
                    Ok(_) => ctx.health.messages_out += 1,
                    Err(e) => tracing::warn!("trace/hops: {}", e.report()),
                }
            }
        } else if ev.is(gripper_in) {
            while let Some(r) = gripper.receive() {
                ctx.health.messages_in += 1;
                driver.on_gripper(&r.msg);
            }
        } else if ev.is(autopilot_in) {
            while let Some(r) = autopilot_sub.receive() {
                ctx.health.messages_in += 1;
                autopilot = Some(r.msg);
            }
        } else if ev.is(bus_cycle) {
            let Some(now) = ctx.now_ns() else {
                return Flow::Continue;
            };
            if let Some(lost) = driver.device_lost_since() {
                let b = backoff.get_or_insert_with(|| Backoff::new(lost, give_up_ns));
                match b.step(now) {
                    Step::Wait => {}
                    Step::Attempt => match uam_servo_bus::open_bus(&spec)
                        .map_err(uam_arm_driver::DriverError::Bus)
                        .and_then(|bus| driver.reattach(bus))
                    {
                        Ok(()) => {
                            tracing::warn!(
                                "arm bus device {device} back after {:.1} s ({} attempts)",
                                b.gone_ns(now) as f64 * 1e-9,
                                b.attempts()
                            );
                            backoff = None;
                        }
                        Err(e) => tracing::debug!("reopening {device}: {e}"),
                    },
                    Step::GiveUp => {
                        gave_up = Some(format!(
                            "arm bus device {device} gone for {:.1} s ({} reopen attempts)",
                            b.gone_ns(now) as f64 * 1e-9,
                            b.attempts()
                        ));
                        return Flow::Stop;
                    }
                }
            }
            let out = driver.cycle(now);
            if let Some(h) = out.hop {
                match hops_out.publish(h) {
                    Ok(_) => ctx.health.messages_out += 1,
                    Err(e) => tracing::warn!("trace/hops: {}", e.report()),
                }
            }
            match joints_out.publish(out.state) {
                Ok(_) => ctx.health.messages_out += 1,
                Err(e) => tracing::warn!("arm/joint_state: {}", e.report()),
            }
            let key = driver.health_key();
            if key != health_key {
                health_key = key;
                set_health(ctx, &driver);
            }
        } else if ev.is(health_tick) {
            set_health(ctx, &driver);
        }
        Flow::Continue
    });
    let (writes, spaced) = driver.write_counts();
    tracing::info!("{writes} goal writes, {spaced} of them waited for the bus spacing");
    // Whatever ended the loop, hold unless on the ground or asked to release.
    while let Some(r) = autopilot_sub.receive() {
        autopilot = Some(r.msg);
    }
    let now = rt.ctx().now_ns().unwrap_or_else(uam_runtime::mono_ns);
    let decision = on_stop(cli.release_on_stop, autopilot.as_ref(), now);
    if decision.releases() && driver.device_lost_since().is_none() {
        match driver.release() {
            Ok(()) => tracing::info!("stop: {}", decision.reason()),
            Err(e) => tracing::warn!("stop: releasing the servos: {e}"),
        }
    } else {
        tracing::warn!("stop: {}", decision.reason());
    }
    result?;
    if let Some(why) = gave_up {
        bail!("{why}; exiting so that the unit is restarted");
    }
    Ok(())
}

fn set_health(ctx: &mut uam_runtime::Ctx, driver: &ArmDriver) {
    let h = driver.health();
    ctx.health.state = Some(h.state);
    ctx.health.detail = h.detail;
    ctx.health.counters = h.counters.to_slots();
    ctx.health.flags = h.flags;
    if h.state == ServiceState::Degraded {
        tracing::trace!("degraded: {}", ctx.health.detail);
    }
}
