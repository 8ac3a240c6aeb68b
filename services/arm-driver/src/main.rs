//! `uam-arm-driver`: drives the arm's servo bus from the planner's
//! joint-rate references and publishes the measured joints.

use anyhow::Context;
use clap::Parser;
use uam_msgs::{NodeId, ServiceState, topics};
use uam_runtime::{CommonArgs, Event, Flow, Runtime, Timer};

use uam_arm_driver::{ArmDriver, bus_spec, core_config};

#[derive(Parser, Debug)]
#[command(version, about = "Arm servo driver of the UAM flight stack")]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    let airframe = cli.common.load_airframe().context("airframe")?;
    let spec = bus_spec(&airframe).context("arm.bus")?;
    let cfg = core_config(&airframe).context("arm joints")?;
    let device = &airframe.arm.bus.device;
    let bus = uam_servo_bus::open_bus(&spec)
        .with_context(|| format!("cannot open arm bus device {device}"))?;
    let rate_hz = airframe.arm.bus.rate_hz;
    let mut driver = ArmDriver::start(bus, cfg, rate_hz)
        .with_context(|| format!("cannot start the servos on {device}"))?;

    let mut rt = Runtime::new("arm-driver", NodeId::ArmDriver, &cli.common, &airframe)?;
    let refs = rt.ipc().subscriber(&topics::PLAN_JOINT_VELOCITY)?;
    let gripper = rt.ipc().subscriber(&topics::PLAN_GRIPPER)?;
    let mut joints_out = rt.ipc().publisher(&topics::ARM_JOINT_STATE)?;
    let mut hops_out = rt.ipc().publisher(&topics::TRACE_HOPS)?;
    set_health(rt.ctx(), &driver);
    tracing::info!("arm bus on {device} at {rate_hz} Hz");

    let mut timers = [Timer::hz(rate_hz)];
    let result = rt.run(&[&refs, &gripper], &mut timers, |ctx, ev| {
        match ev {
            Event::Input(0) => {
                while let Some(r) = refs.receive() {
                    ctx.health.messages_in += 1;
                    if let Err(e) = driver.on_reference(&r.msg, r.recv_ns) {
                        tracing::debug!("reference rejected: {e}");
                    }
                }
            }
            Event::Input(_) => {
                while let Some(r) = gripper.receive() {
                    ctx.health.messages_in += 1;
                    driver.on_gripper(&r.msg);
                }
            }
            Event::Timer(_) => {
                let Some(now) = ctx.now_ns() else {
                    return Flow::Continue;
                };
                let out = driver.cycle(now);
                if let Some(h) = out.hop {
                    match hops_out.publish(h) {
                        Ok(_) => ctx.health.messages_out += 1,
                        Err(e) => tracing::warn!("trace/hops: {e}"),
                    }
                }
                match joints_out.publish(out.state) {
                    Ok(_) => ctx.health.messages_out += 1,
                    Err(e) => tracing::warn!("arm/joint_state: {e}"),
                }
                set_health(ctx, &driver);
            }
        }
        Flow::Continue
    });
    // Release the servos whatever ended the loop.
    if let Err(e) = driver.stop() {
        tracing::warn!("stopping the bus: {e}");
    }
    result?;
    Ok(())
}

fn set_health(ctx: &mut uam_runtime::Ctx, driver: &ArmDriver) {
    let h = driver.health();
    ctx.health.state = Some(h.state);
    ctx.health.detail = h.detail;
    ctx.health.counters = h.counters;
    ctx.health.flags = h.flags;
    if h.state == ServiceState::Degraded {
        tracing::trace!("degraded: {}", ctx.health.detail);
    }
}
