//! Tests of the planner's pure core.

use std::f64::consts::PI;

use hqp::BackendKind;
use uam_config::{Airframe, PlannerMode, SolverBackend};
use uam_kinematics::{BodyPose, UamModel, ee_pose_world};
use uam_msgs::{Phase, SkipReason, UamState};

use crate::tasks::{branch_near, limit_position_rate};
use crate::{
    FLAG_BOX_VIOLATED, GRIP_SETTLE_S, Mission, PhaseParams, Planner, PlannerParams, backend_kind,
    resume,
};

const DT_NS: u64 = 1_000_000_000 / 120;

fn paper() -> (Airframe, uam_config::Mission) {
    let a = Airframe::paper();
    let s = uam_config::Mission::paper(Some(&a)).unwrap();
    (a, s)
}

/// A valid state at `t_ns` with the body at `body`, joints `q`, the EE by FK.
fn state(t_ns: u64, body: [f64; 3], q: [f64; 4], target: [f64; 3], tv: [f64; 3]) -> UamState {
    let mut s = UamState {
        valid: 1,
        body_position_w_m: body,
        joint_count: 4,
        target_position_w_m: target,
        target_velocity_w_mps: tv,
        ..Default::default()
    };
    s.header.stamp_ns = t_ns;
    s.q_rad[..4].copy_from_slice(&q);
    let x = ee_pose_world(&UamModel::paper(), &BodyPose::level(body, 0.0), &q).unwrap();
    s.ee_position_w_m = [x[0], x[1], x[2]];
    s.ee_rpy_rad = [x[3], x[4], x[5]];
    s
}

fn phases() -> PhaseParams {
    PhaseParams::from_mission(&paper().1.phases)
}

#[test]
fn phase_machine_follows_a_scripted_mission() {
    let p = phases();
    let mut m = Mission::new(p.clone());
    let q = [0.0, 0.3, 0.2, 0.0];
    let body = [0.0, 0.0, 1.0];
    let mut t = 0;
    let g = m.update(&state(t, body, q, [2.6, 0.0, 0.75], [0.0; 3]));
    assert_eq!(g.phase, Phase::Steady);
    assert_eq!(g.rows, [true, true, true, false, false, true]);
    let sp = m.setpoint();
    assert!(g.ee_error_m < 1e-12);
    // A single fast sample is noise, not motion.
    t += DT_NS;
    m.update(&state(t, body, q, [2.6, 0.0, 0.75], [0.05, 0.0, 0.0]));
    t += DT_NS;
    assert_eq!(
        m.update(&state(t, body, q, [2.6, 0.0, 0.75], [0.0; 3]))
            .phase,
        Phase::Steady
    );
    // Sustained motion for the debounce time: approach, tracking the target.
    for _ in 0..13 {
        t += DT_NS;
        m.update(&state(t, body, q, [2.6, 0.0, 0.75], [0.1, 0.0, 0.0]));
    }
    let g = m.update(&state(
        t + DT_NS,
        body,
        q,
        [2.6, 0.0, 0.75],
        [0.1, 0.0, 0.0],
    ));
    t += DT_NS;
    assert_eq!(g.phase, Phase::Approach);
    assert_eq!(g.x_t[..3], [2.6, 0.0, 0.75]);
    assert_eq!(g.xdot_t[0], 0.1);
    assert_eq!(g.x_t[4], p.grasp_pitch_rad);
    assert_eq!(g.rows, [true, true, true, false, true, true]);
    assert!(!g.gripper_close);
    // The EE reaches the target: after the dwell, grasp (gripper closes).
    let ee = state(t, body, q, [0.0; 3], [0.0; 3]).ee_position_w_m;
    let near = [ee[0] + 0.01, ee[1], ee[2]];
    let dwell = (p.grasp_dwell_s * 120.0).ceil() as u64;
    for k in 0..=dwell {
        t += DT_NS;
        let g = m.update(&state(t, body, q, near, [0.1, 0.0, 0.0]));
        if k < dwell - 1 {
            assert_eq!(g.phase, Phase::Approach, "k {k}");
        }
    }
    t += DT_NS;
    let g = m.update(&state(t, body, q, near, [0.1, 0.0, 0.0]));
    assert_eq!(g.phase, Phase::Grasp);
    assert!(g.gripper_close);
    // Until the arm driver reports the gripper applied, the UAM stays on the target.
    for _ in 0..(p.gripper_close_s * 120.0) as u64 + 12 {
        t += DT_NS;
        let g = m.update(&state(t, body, q, near, [0.1, 0.0, 0.0]));
        assert_eq!(
            g.phase,
            Phase::Grasp,
            "no rise before the gripper is applied"
        );
        assert_eq!(g.x_t[..3], near);
    }
    // Applied: after its closing time and the settle time, disengage, rising
    // from the EE without the target's velocity.
    let closed = |t| {
        let mut s = state(t, body, q, near, [0.1, 0.0, 0.0]);
        s.gripper_closed = 1;
        s
    };
    let close = ((p.gripper_close_s + GRIP_SETTLE_S) * 120.0).ceil() as u64 + 1;
    for k in 0..close {
        t += DT_NS;
        let g = m.update(&closed(t));
        if k + 2 < close {
            assert_eq!(g.phase, Phase::Grasp, "k {k}");
        }
    }
    let t_dis = t;
    let g = m.update(&closed(t + DT_NS));
    assert_eq!(g.phase, Phase::Disengage);
    assert!(
        (g.x_t[0] - ee[0]).abs() < 1e-9,
        "rises from the EE, not the target"
    );
    assert_eq!(g.xdot_t[0], 0.0);
    assert!(g.xdot_t[2] > 0.0);
    let start_z = g.x_t[2];
    let half = t_dis + (p.disengage_s * 0.5e9) as u64;
    let g = m.update(&state(half, body, q, [9.0, 9.0, 9.0], [0.1, 0.0, 0.0]));
    assert!((g.x_t[2] - start_z - 0.5 * p.disengage_height_m).abs() < 0.01);
    assert!(
        (g.x_t[0] - ee[0]).abs() < 1e-9,
        "the target no longer matters"
    );
    let end = t_dis + (p.disengage_s * 1e9) as u64 + 2 * DT_NS;
    let g = m.update(&state(end, body, q, near, [0.1, 0.0, 0.0]));
    assert_eq!(g.phase, Phase::Hold);
    assert!((g.x_t[2] - start_z - p.disengage_height_m).abs() < 0.01);
    assert_eq!(g.xdot_t, [0.0; 6]);
    assert!(g.gripper_close);
    let _ = sp;
}

#[test]
fn an_interruption_restarts_the_dwell_and_approach_can_be_timed() {
    let mut p = phases();
    p.approach_at_s = 1.0;
    let mut m = Mission::new(p);
    let q = [0.0, 0.3, 0.2, 0.0];
    let body = [0.0, 0.0, 1.0];
    m.update(&state(0, body, q, [2.6, 0.0, 0.75], [0.0; 3]));
    let g = m.update(&state(900_000_000, body, q, [2.6, 0.0, 0.75], [0.0; 3]));
    assert_eq!(g.phase, Phase::Steady);
    let g = m.update(&state(1_000_000_000, body, q, [2.6, 0.0, 0.75], [0.0; 3]));
    assert_eq!(g.phase, Phase::Approach);
    let ee = state(0, body, q, [0.0; 3], [0.0; 3]).ee_position_w_m;
    let mut t = 1_000_000_000;
    for _ in 0..30 {
        t += DT_NS;
        m.update(&state(t, body, q, ee, [0.0; 3]));
    }
    m.interrupt();
    for _ in 0..30 {
        t += DT_NS;
        assert_eq!(
            m.update(&state(t, body, q, ee, [0.0; 3])).phase,
            Phase::Approach
        );
    }
}

fn planner(mode: PlannerMode) -> Planner {
    let (mut a, s) = paper();
    a.planner.mode = mode;
    Planner::from_config(&a, &s).unwrap()
}

#[test]
fn invalid_and_stale_states_hold_at_once_with_zero_references_and_never_move() {
    let mut p = planner(PlannerMode::Paper);
    assert_eq!(p.idle(0).map(|s| s.skip()), Some(Ok(SkipReason::NoState)));
    let mut s = state(
        0,
        [0.0, 0.0, 1.0],
        [0.0, 0.3, 0.2, 0.0],
        [2.6, 0.0, 0.75],
        [0.0; 3],
    );
    let is_zero_hold = |out: &crate::Output, stamp: u64| {
        let (Some(b), Some(j)) = (&out.body, &out.joints) else {
            return false;
        };
        b.velocity_w_mps == [0.0; 3]
            && b.yaw_rate_radps == 0.0
            && j.qdot_radps.iter().all(|&v| v == 0.0)
            && j.count == 4
            && b.header.stamp_ns == stamp
            && j.header.stamp_ns == stamp
            && out.gripper.is_none()
            && out.status.flags & crate::FLAG_SAFETY_HOLD != 0
            && out.status.published == 0
    };
    s.valid = 0;
    let out = p.step(&s, 0);
    assert!(is_zero_hold(&out, 0), "{out:?}");
    assert_eq!(out.status.skip(), Ok(SkipReason::StateInvalid));
    assert_eq!(p.phase(), Phase::Init, "an invalid state starts no mission");
    // A stale state: the hold is stamped now, not with the stale sample time,
    // so that the drivers take it at once.
    s.valid = 1;
    let out = p.step(&s, 150_000_000);
    assert!(is_zero_hold(&out, 150_000_000), "{out:?}");
    assert_eq!(out.status.skip(), Ok(SkipReason::StateStale));
    let out = p.step(&s, 50_000_000);
    assert_eq!(out.status.skip(), Ok(SkipReason::None));
    assert!(out.body.is_some() && out.joints.is_some());
    assert_eq!(out.status.published, 1);
    assert_eq!(out.status.flags & crate::FLAG_SAFETY_HOLD, 0);
    assert_eq!(p.idle(100_000_000), None);
    assert_eq!(
        p.idle(160_000_000).map(|s| s.skip()),
        Some(Ok(SkipReason::NoState))
    );
    // A future-stamped state (another client's clock) gets no actuator message.
    let mut f = s;
    f.header.stamp_ns = 10_000_000_000;
    let out = p.step(&f, 200_000_000);
    assert!(out.body.is_none() && out.joints.is_none() && out.gripper.is_none());
    assert_eq!(out.status.skip(), Ok(SkipReason::StateFuture));
}

#[test]
fn the_planner_never_commands_the_gripper_open_and_repeats_a_close_at_its_rate() {
    let mut p = planner(PlannerMode::Paper);
    let q = [0.0, 0.3, 0.2, 0.0];
    let st = |t| state(t, [0.0, 0.0, 1.0], q, [2.6, 0.0, 0.75], [0.0; 3]);
    for k in 0..130u64 {
        let t = k * DT_NS;
        assert!(
            p.step(&st(t), t).gripper.is_none(),
            "cycle {k}: no open by default"
        );
    }
    // A planner that comes back with the gripper closed: close at once,
    // then again once 0.5 s (2 Hz) have passed: 61 cycles of 8.33 ms.
    let mut p = planner(PlannerMode::Paper);
    p.resume_from(None, "grasp-moving-target");
    let mut sent = Vec::new();
    for k in 0..130u64 {
        let t = k * DT_NS;
        let mut s = st(t);
        s.gripper_closed = 1;
        if let Some(g) = p.step(&s, t).gripper {
            sent.push((k, g.close));
        }
    }
    assert_eq!(sent, vec![(0, 1), (61, 1), (122, 1)]);
    assert_eq!(p.phase(), Phase::Hold);
}

fn snapshot_after(steps: u64) -> (Planner, resume::Snapshot) {
    let mut p = planner(PlannerMode::Paper);
    p.resume_from(None, "grasp-moving-target");
    let q = [0.0, 0.3, 0.2, 0.0];
    let mut snap = None;
    for k in 0..steps {
        let t = k * DT_NS;
        p.step(&state(t, [0.0, 0.0, 1.0], q, [2.6, 0.0, 0.75], [0.0; 3]), t);
        if let Some(s) = p.take_snapshot() {
            snap = Some(s);
        }
    }
    (p, snap.expect("a running mission is saved"))
}

#[test]
fn a_restarted_planner_resumes_the_saved_phase_and_setpoint() {
    let (a, snap) = snapshot_after(30);
    assert_eq!(snap.mission.phase, "steady");
    assert!(!snap.gripper_closed);
    // Saved at the first cycle and then every 100 ms (13 cycles).
    assert_eq!(snap.saved_at_ns, 26 * DT_NS);
    let mut b = planner(PlannerMode::Paper);
    b.resume_from(Some(Ok(snap.clone())), "grasp-moving-target");
    // The EE has drifted 5 cm while the planner was down.
    let t = 40 * DT_NS;
    let s = state(
        t,
        [0.05, 0.0, 1.0],
        [0.0, 0.3, 0.2, 0.0],
        [2.6, 0.0, 0.75],
        [0.0; 3],
    );
    let out = b.step(&s, t);
    assert_eq!(
        b.take_decision(),
        Some(resume::Decision::Resumed {
            phase: Phase::Steady
        })
    );
    assert_eq!(b.mission().setpoint(), a.mission().setpoint());
    assert!(out.body.is_some() && out.gripper.is_none());
    // The goal is the saved setpoint, 5 cm away (a new mission would take the EE: 0).
    assert!(
        (out.status.ee_error_m - 0.05).abs() < 1e-6,
        "{}",
        out.status.ee_error_m
    );
}

#[test]
fn a_snapshot_is_not_trusted_from_another_clock_when_old_moved_or_foreign() {
    let (_, snap) = snapshot_after(30);
    let q = [0.0, 0.3, 0.2, 0.0];
    let at = |t: u64, body: [f64; 3]| state(t, body, q, [2.6, 0.0, 0.75], [0.0; 3]);
    let near = [0.0, 0.0, 1.0];
    for (s, saved, needle) in [
        (at(DT_NS, near), Ok(snap.clone()), "the clock started again"),
        (
            at(snap.saved_at_ns + 31_000_000_000, near),
            Ok(snap.clone()),
            "saved 31.0 s ago",
        ),
        (
            at(snap.saved_at_ns + DT_NS, [0.8, 0.0, 1.0]),
            Ok(snap.clone()),
            "0.80 m from where",
        ),
        (
            at(snap.saved_at_ns + DT_NS, near),
            Ok(resume::Snapshot {
                scenario: "other".into(),
                ..snap.clone()
            }),
            "saved by scenario `other`",
        ),
        (
            at(snap.saved_at_ns + DT_NS, near),
            Err("bad json".to_string()),
            "bad json",
        ),
    ] {
        let (m, d) = resume::decide(Some(saved), &s, &phases(), "grasp-moving-target");
        match &d {
            resume::Decision::Refused { why } => assert!(why.contains(needle), "{why}"),
            other => panic!("{needle}: {other:?}"),
        }
        assert_eq!(m.phase(), Phase::Init, "{needle}: a new mission");
    }
}

#[test]
fn with_the_gripper_closed_an_untrusted_snapshot_holds_here_and_never_opens() {
    let (_, mut snap) = snapshot_after(30);
    snap.gripper_closed = true;
    snap.mission.phase = "disengage".into();
    let q = [0.0, 0.3, 0.2, 0.0];
    // Saved 40 s ago: not trusted, but the object may be in the gripper.
    let t = snap.saved_at_ns + 40_000_000_000;
    let mut s = state(t, [0.0, 0.0, 1.0], q, [2.6, 0.0, 0.75], [0.0; 3]);
    let mut p = planner(PlannerMode::Paper);
    p.resume_from(Some(Ok(snap)), "grasp-moving-target");
    let out = p.step(&s, t);
    assert!(matches!(
        p.take_decision(),
        Some(resume::Decision::HoldClosed { why }) if why.contains("saved 40.0 s ago")
    ));
    assert_eq!(p.phase(), Phase::Hold);
    assert_eq!(out.gripper.map(|g| g.close), Some(1));
    assert!(out.status.ee_error_m < 1e-9, "held where the EE is");
    // Nothing saved at all, but the arm driver reports the gripper closed.
    s.gripper_closed = 1;
    let (m, d) = resume::decide(None, &s, &phases(), "grasp-moving-target");
    assert!(matches!(d, resume::Decision::HoldClosed { .. }));
    assert!(m.gripper_latched());
}

#[test]
fn a_snapshot_file_is_written_whole_and_read_back() {
    let (_, snap) = snapshot_after(30);
    let dir = tempfile::tempdir().unwrap();
    let path = resume::path_in(dir.path());
    assert!(resume::load(&path).is_none());
    resume::save(&path, &snap).unwrap();
    assert_eq!(resume::load(&path), Some(Ok(snap)));
    assert!(!path.with_extension("mission.tmp").exists());
    std::fs::write(&path, "{").unwrap();
    assert!(matches!(resume::load(&path), Some(Err(e)) if e.contains("unreadable")));
}

/// Configurations along a sweep of the joints and the target.
fn configurations() -> Vec<UamState> {
    let mut out = Vec::new();
    for i in 0..24 {
        let f = i as f64 / 23.0;
        let q = [
            0.0,
            -1.3 + 2.6 * f,
            1.05 * (6.0 * f).sin(),
            0.55 * (9.0 * f).cos(),
        ];
        let target = [0.3 + 2.5 * f, 0.4 * (3.0 * f).sin(), 0.6 + 0.3 * f];
        out.push(state(
            i * DT_NS,
            [0.0, 0.0, 1.0],
            q,
            target,
            [0.1, 0.0, 0.0],
        ));
    }
    out
}

#[test]
fn references_stay_inside_the_box_except_nsb() {
    let (lo, hi) = Airframe::paper().xi_bounds();
    for mode in [
        PlannerMode::Paper,
        PlannerMode::HardLimits,
        PlannerMode::Weighted,
        PlannerMode::Nsb,
    ] {
        let mut p = planner(mode);
        // Through steady into the approach (timed), so both row sets are exercised.
        p.step(&configurations()[0], 0);
        let mut outside = 0;
        for (k, s) in configurations().iter().enumerate() {
            let mut s = *s;
            s.header.stamp_ns = 20_000_000_000 + k as u64 * DT_NS;
            s.target_velocity_w_mps = [0.1, 0.0, 0.0];
            let out = p.step(&s, s.header.stamp_ns);
            assert_eq!(out.status.skip(), Ok(SkipReason::None), "{mode:?} k {k}");
            let b = out.body.unwrap();
            let j = out.joints.unwrap();
            let mut xi = b.velocity_w_mps.to_vec();
            xi.push(b.yaw_rate_radps);
            xi.extend_from_slice(&j.qdot_radps[..4]);
            let inside = xi
                .iter()
                .enumerate()
                .all(|(i, v)| *v >= lo[i] - 1e-12 && *v <= hi[i] + 1e-12);
            if mode == PlannerMode::Nsb {
                assert_eq!(!inside, out.status.flags & FLAG_BOX_VIOLATED != 0);
                outside += usize::from(!inside);
            } else {
                assert!(inside, "{mode:?} k {k}: {xi:?}");
            }
            assert!(xi.iter().all(|v| v.is_finite()));
            assert_eq!(xi[4], 0.0, "the locked joint never moves");
        }
        if mode == PlannerMode::Nsb {
            assert!(
                outside > 0,
                "NSB ignores the box; some answers must show it"
            );
        }
    }
}

#[test]
fn hard_limit_mode_never_crosses_a_limit() {
    let (a, _) = paper();
    let mut p = planner(PlannerMode::HardLimits);
    let period = a.planner.period_s;
    // q2 just below its upper limit, the target far below: the joint must not pass.
    let q = [0.0, 1.249, 0.0, 0.0];
    for k in 0..5u64 {
        let t = k * DT_NS;
        let out = p.step(&state(t, [0.0, 0.0, 1.0], q, [0.3, 0.0, 0.2], [0.0; 3]), t);
        let qd = out.joints.unwrap().qdot_radps;
        assert!(q[1] + qd[1] * period <= 1.25 + 1e-12, "q̇2 = {}", qd[1]);
    }
}

#[test]
fn euler_branch_follows_the_target_yaw() {
    let (r, other) = branch_near([-PI / 2.0, 1.2, -PI + 0.01], 0.0);
    assert!(other);
    assert!((r[1] - (PI - 1.2)).abs() < 1e-12);
    assert!(r[2].abs() < 0.02);
    let (r, other) = branch_near([0.1, 0.2, 0.3], 0.25);
    assert!(!other);
    assert_eq!(r, [0.1, 0.2, 0.3]);
}

#[test]
fn position_rate_is_scaled_to_what_the_body_can_fly() {
    let (lo, hi) = Airframe::paper().xi_bounds();
    let mut v = [2.0, 0.2, -0.4, 0.0, 0.3, 0.1];
    limit_position_rate(&mut v, &lo, &hi);
    assert!((v[0] - 0.45).abs() < 1e-12);
    assert!((v[1] / v[0] - 0.1).abs() < 1e-12, "direction kept");
    assert!(v[2] >= -0.18 - 1e-12);
    assert_eq!(v[4], 0.3, "orientation rows untouched");
    let mut small = [0.1, 0.0, 0.05, 0.0, 0.0, 0.0];
    limit_position_rate(&mut small, &lo, &hi);
    assert_eq!(small, [0.1, 0.0, 0.05, 0.0, 0.0, 0.0]);
}

#[test]
fn backends_map_in_one_place() {
    assert_eq!(
        backend_kind(PlannerMode::Paper, SolverBackend::Native),
        BackendKind::Native
    );
    assert_eq!(
        backend_kind(PlannerMode::HardLimits, SolverBackend::Clarabel),
        BackendKind::Clarabel
    );
    assert_eq!(
        backend_kind(PlannerMode::Weighted, SolverBackend::Native),
        BackendKind::Weighted
    );
    assert_eq!(
        backend_kind(PlannerMode::Nsb, SolverBackend::Clarabel),
        BackendKind::Nsb
    );
}

#[test]
fn the_stretched_arm_leaves_downward_by_the_preferred_posture() {
    // Exactly q = 0: J_G vanishes; the preferred posture (the scenario's
    // q2 = 0.02) decides, never the sign of round-off.
    let mut p = planner(PlannerMode::Paper);
    let out = p.step(
        &state(0, [0.0, 0.0, 1.0], [0.0; 4], [2.6, 0.0, 0.75], [0.0; 3]),
        0,
    );
    let qd = out.joints.unwrap().qdot_radps;
    assert!(qd[1] > 0.0, "q̇2 = {}", qd[1]);
    // And with a preferred posture on the other side, the other way.
    let (a, s) = paper();
    let mut pp = PlannerParams::new(&a, &s).unwrap();
    pp.preferred_q = vec![0.0, -0.02, 0.0, 0.0];
    let mut p = Planner::new(pp);
    let out = p.step(
        &state(0, [0.0, 0.0, 1.0], [0.0; 4], [2.6, 0.0, 0.75], [0.0; 3]),
        0,
    );
    assert!(out.joints.unwrap().qdot_radps[1] < 0.0);
}

#[test]
fn mismatched_scenario_is_a_config_error() {
    let (a, mut s) = paper();
    s.preferred_q_rad.pop();
    assert!(PlannerParams::new(&a, &s).is_err());
}

#[test]
fn yaw_row_fades_out_at_the_euler_singularity() {
    use crate::tasks::{YAW_FADE_COS_HIGH, YAW_FADE_COS_LOW, yaw_row_weight};
    assert_eq!(yaw_row_weight(1.0), 1.0);
    assert_eq!(yaw_row_weight(-YAW_FADE_COS_HIGH), 1.0);
    assert_eq!(yaw_row_weight(YAW_FADE_COS_LOW), 0.0);
    assert_eq!(yaw_row_weight(0.0), 0.0);
    let mid = yaw_row_weight(0.5 * (YAW_FADE_COS_LOW + YAW_FADE_COS_HIGH));
    assert!((mid - 0.5).abs() < 1e-12);

    // The arm points the gripper almost straight down (EE pitch 89.7°): the
    // measured ZYX yaw is dominated by noise there (here 0.3 rad off, with
    // roll trading against it as it does at the singularity). The body must
    // not be turned by it, nor the joints flung by the tan θ coupling.
    let body = [0.0, 0.0, 1.0];
    let target = [2.6, 0.0, 0.75];
    let mut p = planner(PlannerMode::Paper);
    p.step(&state(0, body, [0.0, 0.02, 0.0, 0.0], target, [0.0; 3]), 0);
    let q = [0.0, 1.2, 0.37, -0.005];
    let mut s = state(DT_NS, body, q, target, [0.0; 3]);
    assert!(
        (s.ee_rpy_rad[1].abs() - PI / 2.0).abs() < 0.01,
        "pitch {}",
        s.ee_rpy_rad[1]
    );
    s.ee_rpy_rad[0] += 0.3;
    s.ee_rpy_rad[2] += 0.3;
    let out = p.step(&s, DT_NS);
    let yaw_rate = out.body.unwrap().yaw_rate_radps;
    assert!(yaw_rate.abs() < 1e-3, "yaw rate {yaw_rate}");
    let qd = out.joints.unwrap().qdot_radps;
    // Away from the singularity, the same yaw error turns the body.
    let q = [0.0, 0.6, 0.2, 0.0];
    let mut s = state(2 * DT_NS, body, q, target, [0.0; 3]);
    s.ee_rpy_rad[2] += 0.1;
    let far = p.step(&s, 2 * DT_NS).body.unwrap().yaw_rate_radps;
    assert!(far < -0.1, "yaw rate {far} against a +0.1 rad error");
    assert!(qd.iter().all(|v| v.is_finite()));
}

#[test]
fn gated_planner_holds_until_the_autopilot_is_armed_in_offboard() {
    use crate::FLAG_AUTOPILOT_HOLD;
    use uam_msgs::{AutopilotState, FlightMode};
    let autopilot = |armed: bool, mode: FlightMode| AutopilotState {
        armed: u64::from(armed),
        mode: mode as u64,
        heartbeat_ok: 1,
        ..Default::default()
    };
    let body = [0.0, 0.0, 1.0];
    let target = [2.6, 0.0, 0.75];
    let q = [0.0, 0.02, 0.0, 0.0];
    let mut p = planner(PlannerMode::Paper);
    p.gate_on_autopilot();
    let zero = |out: &crate::Output| {
        let b = out.body.expect("zero body reference streams");
        let j = out.joints.expect("zero joint reference streams");
        b.velocity_w_mps == [0.0; 3] && b.yaw_rate_radps == 0.0 && j.qdot_radps == [0.0; 8]
    };
    // No autopilot yet, then armed but not in offboard: hold, mission not started.
    let mut t = 0;
    for a in [None, Some(autopilot(true, FlightMode::Position))] {
        if let Some(a) = a {
            p.on_autopilot(&a, t);
        }
        let out = p.step(&state(t, body, q, target, [0.0; 3]), t);
        assert!(zero(&out), "holds");
        assert_ne!(out.status.flags & FLAG_AUTOPILOT_HOLD, 0);
        assert_eq!(out.status.published, 1);
        assert_eq!(p.phase(), Phase::Init);
        t += DT_NS;
    }
    // Armed in offboard: the mission starts and the arm moves.
    p.on_autopilot(&autopilot(true, FlightMode::Offboard), t);
    let out = p.step(&state(t, body, q, target, [0.0; 3]), t);
    assert_eq!(out.status.flags & FLAG_AUTOPILOT_HOLD, 0);
    assert!(!zero(&out));
    assert_eq!(p.phase(), Phase::Steady);
    t += DT_NS;
    // The pilot takes over (position mode): hold again, the phase kept.
    p.on_autopilot(&autopilot(true, FlightMode::Position), t);
    let out = p.step(&state(t, body, q, target, [0.0; 3]), t);
    assert!(zero(&out));
    assert_eq!(p.phase(), Phase::Steady);
    // A lost heartbeat counts as not engaged.
    let mut a = autopilot(true, FlightMode::Offboard);
    a.heartbeat_ok = 0;
    p.on_autopilot(&a, t);
    assert!(p.holding());
    // Ungated (the default), autopilot states are ignored.
    let mut u = planner(PlannerMode::Paper);
    u.on_autopilot(&autopilot(false, FlightMode::Manual), 0);
    assert!(!u.holding());
    assert!(!zero(&u.step(&state(0, body, q, target, [0.0; 3]), 0)));
}

#[test]
fn a_stale_autopilot_state_holds_the_gated_planner_with_zero_references() {
    use crate::{FLAG_AUTOPILOT_HOLD, FLAG_AUTOPILOT_STALE};
    use uam_msgs::{AutopilotState, FlightMode};
    let engaged = |t_ns: u64| {
        let mut a = AutopilotState {
            armed: 1,
            mode: FlightMode::Offboard as u64,
            heartbeat_ok: 1,
            ..Default::default()
        };
        a.header.stamp_ns = t_ns;
        a
    };
    let (body, target, q) = ([0.0, 0.0, 1.0], [2.6, 0.0, 0.75], [0.0, 0.02, 0.0, 0.0]);
    let mut p = planner(PlannerMode::Paper);
    p.gate_on_autopilot();
    let timeout = p.params().autopilot_timeout_ns;
    assert_eq!(timeout, 200_000_000);
    let moving = |out: &crate::Output| out.joints.is_some_and(|j| j.qdot_radps != [0.0; 8]);
    let t0 = 1_000_000_000;
    p.on_autopilot(&engaged(t0), t0);
    // Within the timeout of the last autopilot state: planning.
    let t = t0 + timeout;
    let out = p.step(&state(t, body, q, target, [0.0; 3]), t);
    assert!(moving(&out));
    assert_eq!(out.status.flags & FLAG_AUTOPILOT_HOLD, 0);
    // The bridge or the autopilot is lost: past the timeout, hold with zero references.
    let t = t0 + timeout + DT_NS;
    let out = p.step(&state(t, body, q, target, [0.0; 3]), t);
    assert!(!moving(&out));
    let b = out.body.expect("zero body reference streams");
    assert_eq!(b.velocity_w_mps, [0.0; 3]);
    assert_ne!(out.status.flags & FLAG_AUTOPILOT_HOLD, 0);
    assert_ne!(out.status.flags & FLAG_AUTOPILOT_STALE, 0);
    assert!(p.autopilot_stale(t));
    // A fresh autopilot state again: planning resumes.
    p.on_autopilot(&engaged(t), t);
    let t = t + DT_NS;
    let out = p.step(&state(t, body, q, target, [0.0; 3]), t);
    assert!(moving(&out));
    assert_eq!(out.status.flags & FLAG_AUTOPILOT_STALE, 0);
    // Ungated, the autopilot's silence does not matter.
    let mut u = planner(PlannerMode::Paper);
    assert!(!u.autopilot_stale(t));
    assert!(moving(&u.step(&state(t, body, q, target, [0.0; 3]), t)));
}

#[test]
fn future_stamped_states_and_autopilot_states_are_dropped_and_counted() {
    use crate::FLAG_AUTOPILOT_STALE;
    use uam_msgs::{AutopilotState, FlightMode};
    let (body, target, q) = ([0.0, 0.0, 1.0], [2.6, 0.0, 0.75], [0.0, 0.02, 0.0, 0.0]);
    let now = 1_000_000_000;
    let ahead = now + 10_000_000_000;
    let mut p = planner(PlannerMode::Paper);
    let out = p.step(&state(ahead, body, q, target, [0.0; 3]), now);
    assert_eq!(out.status.skip(), Ok(SkipReason::StateFuture));
    assert!(out.body.is_none() && out.joints.is_none() && out.gripper.is_none());
    assert_eq!(p.future_stamps(), 1);
    assert_eq!(p.phase(), Phase::Init);
    // Within the margin: now.
    let soon = now + uam_msgs::stamp::FUTURE_MARGIN_NS;
    let out = p.step(&state(soon, body, q, target, [0.0; 3]), now);
    assert_eq!(out.status.skip(), Ok(SkipReason::None));
    // A future-stamped autopilot state does not engage the gate, and a
    // correct one afterwards is taken.
    let mut g = planner(PlannerMode::Paper);
    g.gate_on_autopilot();
    let mut a = AutopilotState {
        armed: 1,
        mode: FlightMode::Offboard as u64,
        heartbeat_ok: 1,
        ..Default::default()
    };
    a.header.stamp_ns = ahead;
    g.on_autopilot(&a, now);
    assert_eq!(g.future_stamps(), 1);
    let out = g.step(&state(now, body, q, target, [0.0; 3]), now);
    assert_ne!(out.status.flags & FLAG_AUTOPILOT_STALE, 0);
    a.header.stamp_ns = now;
    g.on_autopilot(&a, now);
    let out = g.step(&state(now + DT_NS, body, q, target, [0.0; 3]), now + DT_NS);
    assert_eq!(out.status.flags & FLAG_AUTOPILOT_STALE, 0);
    assert!(out.joints.is_some_and(|j| j.qdot_radps != [0.0; 8]));
}

#[test]
fn after_the_grasp_a_target_that_follows_the_ee_is_not_chased() {
    let mut p = phases();
    p.approach_at_s = 0.01;
    p.grasp_dwell_s = 0.0;
    let mut m = Mission::new(p.clone());
    let q = [0.0, 0.3, 0.2, 0.0];
    let body = [0.0, 0.0, 1.0];
    let ee = state(0, body, q, [0.0; 3], [0.0; 3]).ee_position_w_m;
    let o = p.grasp_offset_m;
    let target = [ee[0] - o[0], ee[1] - o[1], ee[2] - o[2]];
    let tv = [0.1, 0.0, 0.0];
    m.update(&state(0, body, q, target, tv));
    let g = m.update(&state(20_000_000, body, q, target, tv));
    assert_eq!(g.phase, Phase::Grasp);
    assert_eq!(g.xdot_t[0], 0.1);
    let grasp = [g.x_t[0], g.x_t[1], g.x_t[2]];
    // The marker is lost after the grasp: the estimator's target follows
    // the EE (stale, not fatal). The goal stays at the last tracked grasp pose, still.
    let mut s = state(
        30_000_000,
        body,
        q,
        [target[0] + 0.05, target[1], target[2]],
        [0.3; 3],
    );
    s.invalid_reasons = uam_msgs::InvalidReasons::TARGET_STALE.bits();
    s.gripper_closed = 1;
    let g = m.update(&s);
    assert_eq!(g.phase, Phase::Grasp);
    assert_eq!([g.x_t[0], g.x_t[1], g.x_t[2]], grasp);
    assert_eq!(g.xdot_t, [0.0; 6]);
}

#[test]
fn each_status_is_counted_under_its_skip_reason_and_a_future_stamp_is_not() {
    use uam_msgs::{PlannerStatus, counters};
    let mut c = counters::Planner::default();
    for (reason, times) in [
        (SkipReason::None, 3),
        (SkipReason::StateInvalid, 2),
        (SkipReason::StateStale, 1),
        (SkipReason::SolverFailed, 4),
        (SkipReason::BadSolution, 5),
        (SkipReason::StateFuture, 6),
    ] {
        for _ in 0..times {
            let st = PlannerStatus {
                skip_reason: reason.into(),
                ..Default::default()
            };
            crate::tally(&mut c, &st);
        }
    }
    assert_eq!(c.to_slots(), [3, 2, 1, 4, 5, 0, 0, 0]);
}

/// A mission that reaches the grasp at 20 ms (timed approach, no dwell),
/// the EE on the grasp pose; the states a gripper servo reports on.
fn grasping(p: &PhaseParams) -> (Mission, impl Fn(u64, bool) -> UamState) {
    let mut m = Mission::new(p.clone());
    let q = [0.0, 0.3, 0.2, 0.0];
    let body = [0.0, 0.0, 1.0];
    let ee = state(0, body, q, [0.0; 3], [0.0; 3]).ee_position_w_m;
    let o = p.grasp_offset_m;
    let target = [ee[0] - o[0], ee[1] - o[1], ee[2] - o[2]];
    let at = move |t: u64, holding: bool| {
        let mut s = state(t, body, q, target, [0.0; 3]);
        s.gripper_configured = 1;
        s.gripper_closed = u64::from(t > 20_000_000);
        s.gripper_holding = u64::from(holding);
        s
    };
    m.update(&at(0, false));
    assert_eq!(m.update(&at(20_000_000, false)).phase, Phase::Grasp);
    (m, at)
}

fn fast_grasp() -> PhaseParams {
    let mut p = phases();
    p.approach_at_s = 0.01;
    p.grasp_dwell_s = 0.0;
    p
}

#[test]
fn with_a_gripper_servo_the_grasp_waits_for_the_measured_hold_before_the_rise() {
    let p = fast_grasp();
    // The closing time alone would have ended the grasp long before.
    assert!(p.gripper_close_s + GRIP_SETTLE_S < 0.5);
    assert!(p.grasp_confirm_timeout_s > 0.7);
    let (mut m, at) = grasping(&p);
    let t0 = 20_000_000;
    let mut t = t0;
    // Closed, not holding: the UAM stays on the target.
    while t < t0 + 600_000_000 {
        t += DT_NS;
        let g = m.update(&at(t, false));
        assert_eq!(g.phase, Phase::Grasp, "{} s", (t - t0) as f64 * 1e-9);
        assert!(g.gripper_close);
    }
    // The hold is reported: the rise starts once it has settled.
    let held_at = t + DT_NS;
    loop {
        t += DT_NS;
        let g = m.update(&at(t, true));
        if g.phase != Phase::Grasp {
            assert_eq!(g.phase, Phase::Disengage);
            assert!(t - held_at >= (GRIP_SETTLE_S * 1e9) as u64);
            break;
        }
        assert!(t < held_at + 200_000_000, "no rise after the hold");
    }
    assert!(!m.grasp_unconfirmed());
}

#[test]
fn once_a_gripper_servo_is_reported_a_state_without_it_does_not_end_the_grasp_on_a_timer() {
    let p = fast_grasp();
    let (mut m, at) = grasping(&p);
    let t0 = 20_000_000;
    let mut t = t0;
    // Closed, not holding, and now and then a state that reports no
    // gripper servo: the grasp still waits for the measured hold.
    while t < t0 + 600_000_000 {
        t += DT_NS;
        let mut st = at(t, false);
        if (t / DT_NS).is_multiple_of(3) {
            st.gripper_configured = 0;
        }
        let g = m.update(&st);
        assert_eq!(g.phase, Phase::Grasp, "{} s", (t - t0) as f64 * 1e-9);
    }
}

#[test]
fn a_grasp_without_the_measured_hold_times_out_to_a_hold_in_place_with_the_gripper_closed() {
    let (a, mut s) = paper();
    s.phases.approach_at_s = 0.01;
    s.phases.grasp_dwell_s = 0.0;
    let mut planner = Planner::from_config(&a, &s).unwrap();
    let p = fast_grasp();
    let timeout = p.grasp_confirm_timeout_s;
    assert_eq!(timeout, crate::params::GRASP_CONFIRM_TIMEOUT_S);
    let (_, at) = grasping(&p);
    let mut grasp_at = None;
    let mut sent = Vec::new();
    let mut hold = None;
    for k in 0..200u64 {
        let t = k * DT_NS;
        let st = at(t, false);
        let out = planner.step(&st, t);
        if let Some(g) = out.gripper {
            sent.push(g.close);
        }
        match planner.phase() {
            Phase::Grasp => {
                grasp_at.get_or_insert(t);
                assert_eq!(out.status.flags & crate::FLAG_GRASP_NOT_CONFIRMED, 0);
            }
            Phase::Hold => {
                let g0 = grasp_at.expect("the grasp came first");
                let waited = (t - g0) as f64 * 1e-9;
                assert!(waited >= timeout && waited < timeout + 0.02, "{waited}");
                hold = Some((out.status, st.ee_position_w_m));
                break;
            }
            ph => assert!(
                matches!(ph, Phase::Steady | Phase::Approach | Phase::Init),
                "{ph:?} before the timeout"
            ),
        }
    }
    let (status, ee) = hold.expect("the timeout ends the grasp");
    assert_ne!(status.flags & crate::FLAG_GRASP_NOT_CONFIRMED, 0);
    assert_eq!(
        crate::health_of(&status, false),
        (
            uam_msgs::ServiceState::Degraded,
            "grasp not confirmed: holding"
        )
    );
    // Held where the EE was, no rise; the gripper only ever commanded closed.
    let snap = planner.mission().snapshot();
    assert!(snap.grasp_unconfirmed);
    let top = snap.rise_from[2] + p.disengage_height_m;
    assert!((top - ee[2]).abs() < 1e-9 && snap.rise_from[0] == ee[0]);
    assert!(!sent.is_empty() && sent.iter().all(|&c| c == 1), "{sent:?}");
    // A hold reported later does not start the rise: the mission stays held.
    for k in 200..260u64 {
        let t = k * DT_NS;
        let out = planner.step(&at(t, true), t);
        assert_eq!(planner.phase(), Phase::Hold);
        assert_ne!(out.status.flags & crate::FLAG_GRASP_NOT_CONFIRMED, 0);
        assert!(out.gripper.is_none_or(|g| g.close == 1));
    }
}
