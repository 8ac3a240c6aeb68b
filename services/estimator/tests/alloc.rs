//! After warm-up, the estimator's step on each input (body and target
//! mocap, joint state, autopilot state) and its health report perform no
//! heap allocation: with every input fresh, and while degraded (the
//! autopilot silent, the detail naming the reason on every state).

use uam_config::{Airframe, FromAirframe};
use uam_estimator::{Estimator, EstimatorParams};
use uam_kinematics::UamModel;
use uam_msgs::{AutopilotState, InvalidReasons, JointState, MocapPose, ServiceState};
use uam_test_support::{CountingAlloc, count_allocations, counter_works};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

const DT_NS: u64 = 1_000_000_000 / 120;

fn pose(t_ns: u64, p: [f64; 3], yaw: f64) -> MocapPose {
    let mut m = MocapPose {
        position_w_m: p,
        rpy_rad: [0.0, 0.0, yaw],
        tracked: 1,
        ..Default::default()
    };
    m.header.stamp_ns = t_ns;
    m
}

fn joints(t_ns: u64, q: [f64; 4]) -> JointState {
    let mut j = JointState {
        count: 4,
        servo_ok_mask: 0b1111,
        ..Default::default()
    };
    j.q_rad[..4].copy_from_slice(&q);
    j.header.stamp_ns = t_ns;
    j
}

fn autopilot(t_ns: u64) -> AutopilotState {
    let mut a = AutopilotState {
        rpy_rad: [0.01, -0.02, 0.3],
        attitude_valid: 1,
        heartbeat_ok: 1,
        ..Default::default()
    };
    a.header.stamp_ns = t_ns;
    a
}

/// Runs cycles `from..to` at 120 Hz; the autopilot speaks while
/// `autopilot_on`. Returns the allocations of each cycle after the first
/// `warm_up`, the last state's reasons and the last health.
fn run(
    est: &mut Estimator,
    detail: &mut String,
    from: u64,
    to: u64,
    warm_up: u64,
    autopilot_on: bool,
) -> (Vec<(u64, u64)>, InvalidReasons, ServiceState) {
    let mut allocating = Vec::new();
    let mut reasons = InvalidReasons::empty();
    let mut health = ServiceState::Error;
    for k in from..to {
        let t = k * DT_NS;
        let x = k as f64 * 0.004;
        let body = pose(t, [x, 0.1, 1.0], 0.2);
        let target = pose(t, [1.5, 0.2 + 0.5 * x, 0.3], 0.0);
        let js = joints(t, [0.1, -0.4 + 0.1 * x.sin(), 0.6, 0.0]);
        let ap = autopilot(t);
        let ((r, h), n) = count_allocations(|| {
            est.on_target(&target, t);
            est.on_joints(&js, t);
            if autopilot_on {
                est.on_autopilot(&ap, t);
            }
            let s = est.on_body(&body, t);
            let h = est.health_into(t, detail);
            (InvalidReasons::from_bits_retain(s.invalid_reasons), h)
        });
        reasons = r;
        health = h;
        if k >= from + warm_up && n > 0 {
            allocating.push((k, n));
        }
    }
    (allocating, reasons, health)
}

#[test]
fn no_allocation_per_state_after_warm_up() {
    assert!(counter_works(), "the counting allocator is not installed");
    let a = Airframe::paper();
    let mut est = Estimator::new(
        EstimatorParams::from_airframe(&a),
        UamModel::from_airframe(&a),
    );
    let mut detail = String::new();
    let (allocating, reasons, health) = run(&mut est, &mut detail, 0, 600, 30, true);
    assert!(reasons.is_empty(), "reasons {reasons}");
    assert_eq!(health, ServiceState::Ok);
    assert!(
        allocating.is_empty(),
        "fresh: allocations (cycle, count) {allocating:?}"
    );

    // The autopilot goes silent: a degraded state whose detail is
    // written on every cycle.
    let (allocating, reasons, health) = run(&mut est, &mut detail, 600, 1200, 60, false);
    assert!(
        reasons.contains(InvalidReasons::AUTOPILOT_STALE),
        "{reasons}"
    );
    assert_eq!(health, ServiceState::Ok);
    assert_eq!(detail, "degraded: autopilot_stale");
    assert!(
        allocating.is_empty(),
        "degraded: allocations (cycle, count) {allocating:?}"
    );
}
