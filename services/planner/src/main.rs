//! `uam-planner`: wires `state` to the planner core and publishes the
//! references and the status.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use uam_config::Scenario;
use uam_msgs::{NodeId, Phase, ServiceState, skip, topics};
use uam_runtime::{CommonArgs, Event, Flow, Runtime, Timer, mono_ns, trace};

use uam_planner::{FLAG_AUTOPILOT_STALE, Planner};

#[derive(Parser, Debug)]
#[command(version, about = "HQP planner of the UAM flight stack")]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
    /// Scenario file: mission phases, grasp tolerance and dwell, preferred
    /// posture (default: the shipped paper experiment).
    #[arg(long, value_name = "FILE", env = "UAM_SCENARIO")]
    scenario: Option<PathBuf>,
    /// Plan without waiting for the autopilot to be armed in offboard mode
    /// (bench use without an autopilot). By default the planner holds, with
    /// zero references, until `autopilot/state` says armed and offboard, and
    /// whenever it leaves offboard.
    #[arg(long)]
    no_autopilot_gate: bool,
}

fn skip_name(r: u64) -> &'static str {
    match r {
        skip::STATE_INVALID => "state invalid",
        skip::STATE_STALE => "state stale",
        skip::SOLVER_FAILED => "solver failed",
        skip::BAD_SOLUTION => "bad solution",
        skip::NO_STATE => "no state",
        skip::STATE_FUTURE => "state stamped in the future",
        _ => "",
    }
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    let airframe = cli.common.load_airframe().context("airframe")?;
    let scenario = match &cli.scenario {
        Some(p) => Scenario::load(p, &[], Some(&airframe)),
        None => Scenario::paper(Some(&airframe)),
    }
    .context("scenario")?;
    let mut planner = Planner::from_config(&airframe, &scenario)?;
    tracing::info!(
        "mode {}, backend {:?}, scenario {}",
        airframe.planner.mode.name(),
        uam_planner::backend_kind(airframe.planner.mode, airframe.planner.backend),
        scenario.name
    );

    let mut rt = Runtime::new("planner", NodeId::Planner, &cli.common, &airframe)?;
    let states = rt.ipc().subscriber(&topics::STATE)?;
    let autopilot = rt.ipc().subscriber(&topics::AUTOPILOT_STATE)?;
    if !cli.no_autopilot_gate {
        planner.gate_on_autopilot();
    }
    let mut body_pub = rt.ipc().publisher(&topics::PLAN_BODY_VELOCITY)?;
    let mut joint_pub = rt.ipc().publisher(&topics::PLAN_JOINT_VELOCITY)?;
    let mut gripper_pub = rt.ipc().publisher(&topics::PLAN_GRIPPER)?;
    let mut status_pub = rt.ipc().publisher(&topics::PLAN_STATUS)?;
    let mut timers = [Timer::hz(10.0)];
    // Counters: 0 published, 1 invalid, 2 stale, 3 solver failures, 4 bad
    // solutions, 5 no-state reports, 6 future-stamped inputs dropped.
    let mut counters = [0u64; 8];

    rt.run(&[&states, &autopilot], &mut timers, |ctx, ev| {
        match ev {
            Event::Input(1) => {
                while let Some(a) = autopilot.receive() {
                    ctx.health.messages_in += 1;
                    let Some(now) = ctx.now_ns() else { continue };
                    let was = planner.holding();
                    planner.on_autopilot(&a.msg, now);
                    counters[6] = planner.future_stamps();
                    if was != planner.holding() {
                        tracing::info!(
                            "autopilot {}",
                            if was {
                                "engaged: planning"
                            } else {
                                "not engaged: holding"
                            }
                        );
                    }
                }
            }
            Event::Input(_) => {
                while let Some(r) = states.receive() {
                    ctx.health.messages_in += 1;
                    let Some(now) = ctx.now_ns() else { continue };
                    let out = planner.step(&r.msg, now);
                    let mut sent = 0;
                    // One send time for the whole cycle's outputs.
                    let hop =
                        trace::forward(&r.msg.header.trace, NodeId::Planner, r.recv_ns, mono_ns());
                    if let Some(mut b) = out.body {
                        b.header.trace = hop;
                        sent += u64::from(body_pub.publish(b).is_ok());
                    }
                    if let Some(mut j) = out.joints {
                        j.header.trace = hop;
                        sent += u64::from(joint_pub.publish(j).is_ok());
                    }
                    if let Some(mut g) = out.gripper {
                        g.header.trace = hop;
                        sent += u64::from(gripper_pub.publish(g).is_ok());
                    }
                    let mut st = out.status;
                    st.header.trace = hop;
                    sent += u64::from(status_pub.publish(st).is_ok());
                    ctx.health.messages_out += sent;
                    let slot = match st.skip_reason {
                        skip::NONE => Some(0),
                        skip::STATE_INVALID => Some(1),
                        skip::STATE_STALE => Some(2),
                        skip::SOLVER_FAILED => Some(3),
                        skip::STATE_FUTURE => None,
                        _ => Some(4),
                    };
                    if let Some(slot) = slot {
                        counters[slot] += 1;
                    }
                    counters[6] = planner.future_stamps();
                    ctx.health.counters = counters;
                    ctx.health.flags = st.flags;
                    if st.skip_reason == skip::NONE {
                        ctx.health.state = Some(ServiceState::Ok);
                        ctx.health.detail = if st.flags & FLAG_AUTOPILOT_STALE != 0 {
                            // An input is missing: degraded, holding.
                            ctx.health.state = Some(ServiceState::Degraded);
                            "holding: autopilot state stale".to_string()
                        } else if planner.holding() {
                            "holding: autopilot not in offboard".to_string()
                        } else {
                            Phase::from_u64(st.phase).name().to_string()
                        };
                    } else {
                        ctx.health.state = Some(ServiceState::Degraded);
                        ctx.health.detail = skip_name(st.skip_reason).to_string();
                    }
                }
            }
            Event::Timer(_) => {
                if let Some(now) = ctx.now_ns()
                    && let Some(mut st) = planner.idle(now)
                {
                    let mono = mono_ns();
                    st.header.trace = trace::start(0, NodeId::Planner, mono, mono);
                    if status_pub.publish(st).is_ok() {
                        ctx.health.messages_out += 1;
                    }
                    counters[5] += 1;
                    ctx.health.counters = counters;
                    ctx.health.state = Some(ServiceState::Degraded);
                    ctx.health.detail = skip_name(skip::NO_STATE).to_string();
                }
            }
        }
        Flow::Continue
    })?;
    Ok(())
}
