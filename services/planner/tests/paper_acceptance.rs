//! The three-level HQP of the paper's UAM (Tables I, II) at q = 0 in hover,
//! solved by the strict-priority backends:
//!
//! - EE target 0.1 m ahead along world x: Eq. 8 asks 0.11 m/s, which the
//!   UAM can fly, so level 1 is met exactly (residual 0);
//! - EE target 1 m ahead: Eq. 8 asks 1.1 m/s along x, beyond the body's
//!   0.5 m/s bound; with the arm stretched along x its joints only move the
//!   EE vertically, so the x velocity sits on its bound and level 1's
//!   residual is the unreachable 0.6 m/s.
//!
//! Level 1 takes Eq. 8 as it is here (the planner itself scales an
//! unreachable position rate down to what the body can fly).

use hqp::{BackendKind, Solution, Solver};
use nalgebra::DVector;
use uam_config::{Airframe, Scenario};
use uam_kinematics::{BodyPose, UamModel, ee_pose_world};
use uam_msgs::{Phase, UamState};
use uam_planner::{Goal, PlannerParams, tasks};

const BODY: [f64; 3] = [0.0, 0.0, 1.0];
/// Table II: |ẋ_b| ≤ 0.5 m/s.
const VX_MAX: f64 = 0.5;

fn hover_at_q0() -> (PlannerParams, UamState) {
    let a = Airframe::paper();
    let s = Scenario::paper(Some(&a)).unwrap();
    let pp = PlannerParams::new(&a, &s.mission).unwrap();
    let q = [0.0; 4];
    let x = ee_pose_world(&UamModel::paper(), &BodyPose::level(BODY, 0.0), &q).unwrap();
    let st = UamState {
        valid: 1,
        body_position_w_m: BODY,
        joint_count: 4,
        ee_position_w_m: [x[0], x[1], x[2]],
        ee_rpy_rad: [x[3], x[4], x[5]],
        ..Default::default()
    };
    (pp, st)
}

/// Solves with the EE target `dx` ahead along world x; returns the
/// solution, level 1's rows, and Eq. 8's desired x rate.
fn solve_ahead(dx: f64, backend: BackendKind) -> (Solution, hqp::Level, f64) {
    let (pp, st) = hover_at_q0();
    let e = st.ee_position_w_m;
    let r = st.ee_rpy_rad;
    let goal = Goal {
        phase: Phase::Approach,
        x_t: [e[0] + dx, e[1], e[2], r[0], r[1], r[2]],
        xdot_t: [0.0; 6],
        // The approach rows: x, y, z, pitch, yaw.
        rows: [true, true, true, false, true, true],
        gripper_close: false,
        ee_error_m: dx,
    };
    let mut t = tasks::build(&pp, &st, &goal).unwrap();
    let l1 = &mut t.problem.levels[0];
    assert_eq!(l1.a.nrows(), 5, "five EE rows at q = 0");
    // Eq. 8 unscaled: ẋ_d = K1 (x_t − x_e), only x non-zero.
    let want = pp.k1[0] * dx;
    l1.b = DVector::from_column_slice(&[want, 0.0, 0.0, 0.0, 0.0]);
    let l1 = l1.clone();
    let sol = Solver::new(backend).solve(&t.problem).unwrap();
    (sol, l1, want)
}

#[test]
fn a_reachable_target_meets_level_one_exactly() {
    for backend in [BackendKind::Native, BackendKind::Clarabel] {
        let (sol, l1, want) = solve_ahead(0.1, backend);
        assert!((want - 0.11).abs() < 1e-12);
        let r = sol.levels[0].residual_norm;
        assert!(r < 1e-6, "{backend:?}: level-1 residual {r}");
        let ee = &l1.a * &sol.x;
        assert!(
            (ee[0] - 0.11).abs() < 1e-6,
            "{backend:?}: EE x rate {}",
            ee[0]
        );
        assert!(ee.rows(1, 4).amax() < 1e-6, "{backend:?}: {ee}");
    }
}

#[test]
fn an_unreachable_target_puts_x_on_its_bound_and_leaves_the_rest() {
    for backend in [BackendKind::Native, BackendKind::Clarabel] {
        let (sol, l1, want) = solve_ahead(1.0, backend);
        assert!(want > VX_MAX);
        // The body flies as fast as it may along x ...
        assert!(
            (sol.x[0] - VX_MAX).abs() < 1e-6,
            "{backend:?}: vx {}",
            sol.x[0]
        );
        assert!(sol.active_bounds.contains(&0), "{backend:?}");
        // ... the stretched arm adds nothing along x, the other rows hold ...
        let ee = &l1.a * &sol.x;
        assert!(
            (ee[0] - VX_MAX).abs() < 1e-6,
            "{backend:?}: EE x rate {}",
            ee[0]
        );
        assert!(ee.rows(1, 4).amax() < 1e-6, "{backend:?}: {ee}");
        // ... and level 1's residual is exactly the unreachable part.
        let r = sol.levels[0].residual_norm;
        assert!(
            (r - (want - VX_MAX)).abs() < 1e-6,
            "{backend:?}: residual {r}, unreachable {}",
            want - VX_MAX
        );
    }
}
