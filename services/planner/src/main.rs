//! `uam-planner`: wires `state` to the planner core and publishes the
//! references and the status.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use uam_config::{Mission, PAPER_SCENARIO_NAME};
use uam_msgs::{NodeId, ServiceState, SkipReason, counters, topics};
use uam_runtime::{CommonArgs, Flow, Runtime, Timer, mono_ns, trace};

use uam_planner::{Planner, health_of, resume, tally};

#[derive(Parser, Debug)]
#[command(version, about = "HQP planner of the UAM flight stack")]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
    /// Scenario file, of which the planner reads only `[mission]`: phases,
    /// grasp tolerance and dwell, preferred posture (default: the shipped
    /// paper experiment).
    #[arg(long, value_name = "FILE", env = "UAM_SCENARIO")]
    scenario: Option<PathBuf>,
    /// Plan without waiting for the autopilot to be armed in offboard mode
    /// (bench use without an autopilot). By default the planner holds, with
    /// zero references, until `autopilot/state` says armed and offboard, and
    /// whenever it leaves offboard.
    #[arg(long)]
    no_autopilot_gate: bool,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    let airframe = cli.common.load_airframe().context("airframe")?;
    let mission = match &cli.scenario {
        Some(p) => Mission::load(p, &[], Some(&airframe)),
        None => Mission::paper(Some(&airframe)),
    }
    .context("scenario mission")?;
    let mut planner = Planner::from_config(&airframe, &mission)?;
    tracing::info!(
        "mode {}, backend {:?}, mission of {}",
        airframe.planner.mode.name(),
        uam_planner::backend_kind(airframe.planner.mode, airframe.planner.backend),
        cli.scenario.as_deref().map_or_else(
            || PAPER_SCENARIO_NAME.to_string(),
            |p| p.display().to_string()
        )
    );

    let mut rt = Runtime::new("planner", NodeId::Planner, &cli.common, &airframe)?;
    // On the control path: `runtime.cpus` and `runtime.rt_priority` apply.
    uam_runtime::control_path(&airframe.runtime)?;
    let states = rt.ipc().subscriber(&topics::STATE)?;
    let autopilot = rt.ipc().subscriber(&topics::AUTOPILOT_STATE)?;
    if !cli.no_autopilot_gate {
        planner.gate_on_autopilot();
    }
    // The mission outlives a restart in the runtime directory.
    let snapshot_path = uam_config::override_latch::latch_dir(
        std::env::var("RUNTIME_DIRECTORY").ok().as_deref(),
        None,
    )
    .map(|d| resume::path_in(&d));
    match &snapshot_path {
        Some(p) => {
            planner.resume_from(resume::load(p), &resume::mission_id(&mission));
            tracing::info!("mission saved to {}", p.display());
        }
        None => tracing::warn!(
            "no runtime directory ($RUNTIME_DIRECTORY or {}): the mission is not saved, a restart starts it again",
            uam_config::override_latch::RUN_DIR
        ),
    }
    let mut save_failed = false;
    let mut body_pub = rt.ipc().publisher(&topics::PLAN_BODY_VELOCITY)?;
    let mut joint_pub = rt.ipc().publisher(&topics::PLAN_JOINT_VELOCITY)?;
    let mut gripper_pub = rt.ipc().publisher(&topics::PLAN_GRIPPER)?;
    let mut status_pub = rt.ipc().publisher(&topics::PLAN_STATUS)?;
    // The autopilot first: a wake-up with both pending applies a pilot's
    // takeover before it plans.
    let autopilot_in = rt.attach(&autopilot);
    let states_in = rt.attach(&states);
    let idle_tick = rt.timer(Timer::hz(10.0));
    let mut counters = counters::Planner::default();

    /// Applies every pending `autopilot/state`.
    fn take_autopilot(
        autopilot: &uam_runtime::Subscriber<uam_msgs::AutopilotState>,
        planner: &mut Planner,
        ctx: &mut uam_runtime::Ctx,
        counters: &mut counters::Planner,
    ) {
        while let Some(a) = autopilot.receive() {
            ctx.health.messages_in += 1;
            let Some(now) = ctx.now_ns() else { continue };
            let was = planner.holding();
            planner.on_autopilot(&a.msg, now);
            counters.future_stamps = planner.future_stamps();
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

    rt.spin(|ctx, ev| {
        if ev.is(autopilot_in) {
            take_autopilot(&autopilot, &mut planner, ctx, &mut counters);
        } else if ev.is(states_in) {
            while let Some(r) = states.receive() {
                ctx.health.messages_in += 1;
                // A mode change that arrived while this state waited is
                // applied before the state is planned on.
                take_autopilot(&autopilot, &mut planner, ctx, &mut counters);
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
                tally(&mut counters, &st);
                counters.future_stamps = planner.future_stamps();
                ctx.health.counters = counters.to_slots();
                ctx.health.flags = st.flags;
                let (state, detail) = health_of(&st, planner.holding());
                ctx.health.state = Some(state);
                // Into the health's buffer: no allocation per cycle.
                ctx.health.detail.clear();
                ctx.health.detail.push_str(detail);
                // Off the references' path: the log and the mission file
                // (a write every 100 ms) after the publishes.
                if let Some(d) = planner.take_decision() {
                    tracing::info!("{d}");
                }
                if let (Some(snap), Some(p)) = (planner.take_snapshot(), &snapshot_path) {
                    match resume::save(p, &snap) {
                        Ok(()) => save_failed = false,
                        Err(e) if !save_failed => {
                            save_failed = true;
                            tracing::warn!("cannot save the mission to {}: {e}", p.display());
                        }
                        Err(_) => {}
                    }
                }
            }
        } else if ev.is(idle_tick)
            && let Some(now) = ctx.now_ns()
            && let Some(mut st) = planner.idle(now)
        {
            let mono = mono_ns();
            st.header.trace = trace::start(0, NodeId::Planner, mono, mono);
            if status_pub.publish(st).is_ok() {
                ctx.health.messages_out += 1;
            }
            counters.no_state += 1;
            ctx.health.counters = counters.to_slots();
            ctx.health.state = Some(ServiceState::Degraded);
            ctx.health.detail = SkipReason::NoState.to_string();
        }
        Flow::Continue
    })?;
    Ok(())
}
