//! `uam-estimator`: wires the mocap, joint and autopilot topics to the
//! estimator core and publishes `state`.

use anyhow::Context;
use clap::Parser;
use uam_config::FromAirframe;
use uam_msgs::{NodeId, ServiceState, topics};
use uam_runtime::{CommonArgs, Ctx, Flow, Runtime, Timer, mono_ns, trace};

use uam_estimator::{Estimator, EstimatorParams};

#[derive(Parser, Debug)]
#[command(version, about = "State estimation of the UAM flight stack")]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
}

/// Copies the estimator's health and counters into the report.
fn report(ctx: &mut Ctx, est: &Estimator, now: u64, no_clock: u64) {
    ctx.health.counters = est.counters.health(no_clock).to_slots();
    ctx.health.state = Some(est.health_into(now, &mut ctx.health.detail));
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    let airframe = cli.common.load_airframe().context("airframe")?;
    let params = EstimatorParams::from_airframe(&airframe);
    let mut est = Estimator::new(params, uam_kinematics::UamModel::from_airframe(&airframe));

    let mut rt = Runtime::new("estimator", NodeId::Estimator, &cli.common, &airframe)?;
    // On the control path: `runtime.cpus` and `runtime.rt_priority` apply.
    uam_runtime::control_path(&airframe.runtime)?;
    let body = rt.ipc().subscriber(&topics::MOCAP_BODY)?;
    let target = rt.ipc().subscriber(&topics::MOCAP_TARGET)?;
    let joints = rt.ipc().subscriber(&topics::ARM_JOINT_STATE)?;
    let autopilot = rt.ipc().subscriber(&topics::AUTOPILOT_STATE)?;
    let mut out = rt.ipc().publisher(&topics::STATE)?;
    let mut no_clock = 0u64;
    // No mocap yet: an error until the first body sample.
    rt.ctx().health.state = Some(ServiceState::Error);
    rt.ctx().health.detail = "no mocap".to_string();
    // Every input wakes the same handler, which reads all of them.
    rt.attach(&body);
    rt.attach(&target);
    rt.attach(&joints);
    rt.attach(&autopilot);
    let report_tick = rt.timer(Timer::hz(airframe.rates.health_hz));

    rt.spin(|ctx, ev| {
        // `None` in sim-clock mode before the first tick: nothing can be judged.
        let clock = ctx.now_ns();
        if ev.is(report_tick) {
            if let Some(now) = clock {
                report(ctx, &est, now, no_clock);
            }
            return Flow::Continue;
        }
        // Auxiliary inputs first, so that a body sample sees the newest of them.
        while let Some(r) = target.receive() {
            ctx.health.messages_in += 1;
            if let Some(now) = clock {
                est.on_target(&r.msg, now);
            }
        }
        while let Some(r) = joints.receive() {
            ctx.health.messages_in += 1;
            if let Some(now) = clock {
                est.on_joints(&r.msg, now);
            }
        }
        while let Some(r) = autopilot.receive() {
            ctx.health.messages_in += 1;
            if let Some(now) = clock {
                est.on_autopilot(&r.msg, now);
            }
        }
        while let Some(r) = body.receive() {
            ctx.health.messages_in += 1;
            let Some(now) = ctx.now_ns() else {
                no_clock += 1;
                continue;
            };
            let mut s = est.on_body(&r.msg, now);
            s.header.trace =
                trace::forward(&r.msg.header.trace, NodeId::Estimator, r.recv_ns, mono_ns());
            match out.publish(s) {
                Ok(_) => ctx.health.messages_out += 1,
                Err(e) => tracing::warn!("state: {}", e.report()),
            }
            report(ctx, &est, now, no_clock);
            ctx.health.flags = s.invalid_reasons;
        }
        Flow::Continue
    })?;
    Ok(())
}
