//! The real estimator and planner binaries on a fresh IPC prefix, fed
//! scripted mocap, joint and autopilot messages: the references point at the
//! target, stay inside the bounds and carry both hops; after the estimator
//! dies, no reference follows and the status says why.

mod support;

use std::time::{Duration, Instant};

use uam_config::Airframe;
use uam_msgs::{
    BodyVelocityRef, JointVelocityRef, NodeId, Phase, PlannerStatus, SkipReason, Trace, topics,
};
use uam_runtime::{Ipc, mono_ns};

use support::{Sources, binaries, spawn, unique_prefix};

const PERIOD: Duration = Duration::from_nanos(1_000_000_000 / 120);

fn hops_ok(t: &Trace) -> bool {
    let h = t.hops();
    let est = h.iter().position(|x| x.node_id == NodeId::Estimator as u64);
    let pl = h.iter().position(|x| x.node_id == NodeId::Planner as u64);
    match (est, pl) {
        (Some(e), Some(p)) if e < p => {
            h[e].recv_ns <= h[e].send_ns
                && h[e].send_ns <= h[p].recv_ns
                && h[p].recv_ns <= h[p].send_ns
                && h[0].node_id == NodeId::Tool as u64
        }
        _ => false,
    }
}

#[test]
fn estimator_and_planner_processes_follow_the_target_and_stop_on_loss() {
    let (planner_bin, estimator_bin) = binaries(env!("CARGO_BIN_EXE_uam-planner"));
    let p = unique_prefix("mp");
    let ipc = Ipc::new("uam-test-harness", &p).unwrap();
    let bodies = ipc.subscriber(&topics::PLAN_BODY_VELOCITY).unwrap();
    let joints = ipc.subscriber(&topics::PLAN_JOINT_VELOCITY).unwrap();
    let statuses = ipc.subscriber(&topics::PLAN_STATUS).unwrap();
    let mut src = Sources::new(&ipc);
    let mut estimator = spawn(&estimator_bin, &p, &[]);
    // No autopilot in this test: plan on the states alone.
    let _planner = spawn(&planner_bin, &p, &["--no-autopilot-gate"]);

    let airframe = Airframe::paper();
    let (lo, hi) = airframe.xi_bounds();
    let mut body_refs: Vec<(u64, BodyVelocityRef)> = Vec::new();
    let mut joint_refs: Vec<(u64, JointVelocityRef)> = Vec::new();
    let mut stats: Vec<(u64, PlannerStatus)> = Vec::new();
    let drain = |body_refs: &mut Vec<_>, joint_refs: &mut Vec<_>, stats: &mut Vec<_>| {
        while let Some(r) = bodies.receive() {
            body_refs.push((r.recv_ns, r.msg));
        }
        while let Some(r) = joints.receive() {
            joint_refs.push((r.recv_ns, r.msg));
        }
        while let Some(r) = statuses.receive() {
            stats.push((r.recv_ns, r.msg));
        }
    };

    // Play until the planner has been approaching for a second (slow machines: up to 60 s).
    let start = Instant::now();
    let mut approach_since: Option<Instant> = None;
    let mut next = Instant::now();
    while approach_since.is_none_or(|t| t.elapsed() < Duration::from_secs(1)) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no approach within 60 s: {} body refs, {} statuses",
            body_refs.len(),
            stats.len()
        );
        src.tick();
        drain(&mut body_refs, &mut joint_refs, &mut stats);
        if approach_since.is_none()
            && stats
                .last()
                .is_some_and(|(_, s)| s.phase == Phase::Approach as u64)
        {
            approach_since = Some(Instant::now());
        }
        next += PERIOD;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    assert!(!body_refs.is_empty() && !joint_refs.is_empty());

    // Every reference carries the trace with both hops and is inside the box.
    for (_, b) in &body_refs {
        assert!(hops_ok(&b.header.trace), "{:?}", b.header.trace.hops());
        for i in 0..3 {
            assert!(b.velocity_w_mps[i] >= lo[i] - 1e-9 && b.velocity_w_mps[i] <= hi[i] + 1e-9);
        }
        assert!(b.yaw_rate_radps >= lo[3] - 1e-9 && b.yaw_rate_radps <= hi[3] + 1e-9);
    }
    for (_, j) in &joint_refs {
        assert!(hops_ok(&j.header.trace));
        assert_eq!(j.count, 4);
        for k in 0..4 {
            assert!(j.qdot_radps[k] >= lo[4 + k] - 1e-9 && j.qdot_radps[k] <= hi[4 + k] + 1e-9);
        }
    }
    // During the approach the body flies toward the target (+x, 2.6 m ahead).
    let approach_refs: Vec<BodyVelocityRef> = body_refs
        .iter()
        .filter(|(_, b)| {
            stats.iter().any(|(_, s)| {
                s.header.stamp_ns == b.header.stamp_ns && s.phase == Phase::Approach as u64
            })
        })
        .map(|(_, b)| *b)
        .collect();
    assert!(!approach_refs.is_empty());
    let last = approach_refs[approach_refs.len() - 1];
    assert!(
        last.velocity_w_mps[0] > 0.2,
        "vx = {}",
        last.velocity_w_mps[0]
    );
    assert!(last.velocity_w_mps[1].abs() < 0.05);

    // Kill the estimator: no reference later than 100 ms after, the status says why.
    estimator.kill().expect("kill the estimator");
    let killed = mono_ns();
    let until = Instant::now() + Duration::from_millis(800);
    while Instant::now() < until {
        src.tick();
        drain(&mut body_refs, &mut joint_refs, &mut stats);
        next += PERIOD;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    std::thread::sleep(Duration::from_millis(50));
    drain(&mut body_refs, &mut joint_refs, &mut stats);
    let late = |t: &u64| *t > killed + 100_000_000;
    assert!(
        !body_refs.iter().any(|(t, _)| late(t)),
        "body reference after the estimator died"
    );
    assert!(
        !joint_refs.iter().any(|(t, _)| late(t)),
        "joint reference after the estimator died"
    );
    let after: Vec<_> = stats
        .iter()
        .filter(|(t, _)| *t > killed + 150_000_000)
        .collect();
    assert!(!after.is_empty(), "no status after the estimator died");
    for (_, s) in &after {
        assert_eq!(s.published, 0);
        assert!(
            matches!(s.skip(), Ok(SkipReason::NoState | SkipReason::StateStale)),
            "skip {}",
            s.skip_reason
        );
    }
}
