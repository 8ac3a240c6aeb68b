//! `uam-estimator`: wires the mocap, joint and autopilot topics to the
//! estimator core and publishes `state`.

use anyhow::Context;
use clap::Parser;
use uam_msgs::{NodeId, ServiceState, invalid, topics};
use uam_runtime::{CommonArgs, Event, Flow, Runtime, mono_ns, trace};

use uam_estimator::{Estimator, EstimatorParams};

#[derive(Parser, Debug)]
#[command(version, about = "State estimation of the UAM flight stack")]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
}

fn reasons_text(bits: u64) -> String {
    let names: Vec<&str> = invalid::NAMES
        .iter()
        .enumerate()
        .filter(|(i, _)| bits & (1 << i) != 0)
        .map(|(_, n)| *n)
        .collect();
    names.join(",")
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    let airframe = cli.common.load_airframe().context("airframe")?;
    let params = EstimatorParams::from_airframe(&airframe);
    let mut est = Estimator::new(params, uam_kinematics::UamModel::from_airframe(&airframe));

    let mut rt = Runtime::new("estimator", NodeId::Estimator, &cli.common, &airframe)?;
    let body = rt.ipc().subscriber(&topics::MOCAP_BODY)?;
    let target = rt.ipc().subscriber(&topics::MOCAP_TARGET)?;
    let joints = rt.ipc().subscriber(&topics::ARM_JOINT_STATE)?;
    let autopilot = rt.ipc().subscriber(&topics::AUTOPILOT_STATE)?;
    let mut out = rt.ipc().publisher(&topics::STATE)?;
    let mut no_clock = 0u64;

    rt.run(
        &[&body, &target, &joints, &autopilot],
        &mut [],
        |ctx, ev| {
            if !matches!(ev, Event::Input(_)) {
                return Flow::Continue;
            }
            // Auxiliary inputs first, so that a body sample sees the newest of them.
            while let Some(r) = target.receive() {
                ctx.health.messages_in += 1;
                est.on_target(&r.msg);
            }
            while let Some(r) = joints.receive() {
                ctx.health.messages_in += 1;
                est.on_joints(&r.msg);
            }
            while let Some(r) = autopilot.receive() {
                ctx.health.messages_in += 1;
                est.on_autopilot(&r.msg);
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
                    Err(e) => tracing::warn!("state: {e}"),
                }
                let c = &est.counters;
                ctx.health.counters = [
                    c.outliers,
                    c.non_finite,
                    ctx.health.messages_out,
                    c.invalid_states,
                    c.out_of_order,
                    c.untracked,
                    c.resets,
                    no_clock,
                ];
                if s.valid == 0 {
                    ctx.health.state = Some(ServiceState::Degraded);
                    ctx.health.detail = format!("invalid: {}", reasons_text(s.invalid_reasons));
                } else {
                    ctx.health.state = Some(ServiceState::Ok);
                    ctx.health.detail = if s.invalid_reasons != 0 {
                        format!("degraded: {}", reasons_text(s.invalid_reasons))
                    } else {
                        String::new()
                    };
                }
                ctx.health.flags = s.invalid_reasons;
            }
            Flow::Continue
        },
    )?;
    Ok(())
}
