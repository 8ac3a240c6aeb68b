//! After warm-up, the planner's step on a state performs no heap
//! allocation, through the whole paper mission (approach, grasp, rise,
//! hold) on a kinematic plant.

#[path = "support/plant.rs"]
mod plant;

use uam_config::{Airframe, Scenario};
use uam_msgs::{Phase, SkipReason};
use uam_planner::Planner;
use uam_test_support::{CountingAlloc, count_allocations, counter_works};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn no_allocation_per_planned_state_after_warm_up() {
    assert!(counter_works(), "the counting allocator is not installed");
    let a = Airframe::paper();
    let s = Scenario::paper(Some(&a)).expect("scenario");
    let mut planner = Planner::from_config(&a, &s.mission).expect("planner");
    // With a scenario id the step also keeps the mission's snapshot due.
    planner.resume_from(None, "alloc-test");
    let mut plant = plant::Plant::new(&a, &s);
    let dt = 1.0 / 120.0;
    let warm_up = 60;
    let mut allocating = Vec::new();
    let mut phases = Vec::new();
    let mut steady = 0;
    for k in 0..(40.0 / dt) as u64 {
        let t_ns = (k as f64 * dt * 1e9) as u64;
        let st = plant.state(t_ns);
        let (out, n) = count_allocations(|| planner.step(&st, t_ns));
        assert_eq!(out.status.skip(), Ok(SkipReason::None), "cycle {k}");
        // Off the step: the snapshot handed out for saving.
        let _ = planner.take_snapshot();
        let _ = planner.take_decision();
        if k >= warm_up {
            steady += 1;
            if n > 0 {
                allocating.push((k, planner.phase(), n));
            }
        }
        if phases.last() != Some(&planner.phase()) {
            phases.push(planner.phase());
        }
        let (Some(b), Some(j)) = (out.body, out.joints) else {
            panic!("no references at cycle {k}");
        };
        let mut xi = b.velocity_w_mps.to_vec();
        xi.push(b.yaw_rate_radps);
        xi.extend_from_slice(&j.qdot_radps[..4]);
        plant.apply(&xi, dt);
    }
    // The run went through the mission, not one phase only.
    for p in [Phase::Approach, Phase::Grasp, Phase::Disengage, Phase::Hold] {
        assert!(phases.contains(&p), "phase {p:?} not reached: {phases:?}");
    }
    assert!(
        allocating.is_empty(),
        "{} of {steady} steady cycles allocated (cycle, phase, count): {:?}",
        allocating.len(),
        &allocating[..allocating.len().min(20)]
    );
}
