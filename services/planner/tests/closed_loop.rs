//! The planner in closed loop with a kinematic plant (body += v dt,
//! q += q̇ dt) from the scenario's initial state: the steady phase brings the
//! arm's CoG under the body while the EE holds its setpoint, the approach
//! reaches the moving target, and no command chatters between its bounds.

use uam_config::{Airframe, PlannerMode, Scenario};
use uam_msgs::Phase;
use uam_planner::Planner;

#[path = "support/plant.rs"]
mod plant;
use plant::Plant;

const HZ: f64 = 120.0;

struct Run {
    /// (t, phase, ee error, cog shift, ξ)
    log: Vec<(f64, Phase, f64, f64, Vec<f64>)>,
    /// Joint positions of every cycle.
    qs: Vec<Vec<f64>>,
    setpoint: [f64; 3],
    max_hold_error: f64,
    plant: Plant,
}

fn run(mode: PlannerMode, until_s: f64, stop_at: Option<Phase>) -> Run {
    let mut a = Airframe::paper();
    a.planner.mode = mode;
    let s = Scenario::paper(Some(&a)).unwrap();
    let mut planner = Planner::from_config(&a, &s.mission).unwrap();
    let mut plant = Plant::new(&a, &s);
    let (lo, hi) = a.xi_bounds();
    let dt = 1.0 / HZ;
    let mut log = Vec::new();
    let mut qs = Vec::new();
    let mut max_hold_error = 0.0_f64;
    let mut k = 0u64;
    loop {
        let t_ns = (k as f64 * dt * 1e9) as u64;
        let t = t_ns as f64 * 1e-9;
        if t > until_s {
            break;
        }
        let st = plant.state(t_ns);
        let out = planner.step(&st, t_ns);
        assert_eq!(
            out.status.published, 1,
            "skip {} at {t}",
            out.status.skip_reason
        );
        let b = out.body.unwrap();
        let j = out.joints.unwrap();
        let mut xi = vec![
            b.velocity_w_mps[0],
            b.velocity_w_mps[1],
            b.velocity_w_mps[2],
            b.yaw_rate_radps,
        ];
        xi.extend_from_slice(&j.qdot_radps[..plant.q.len()]);
        if mode != PlannerMode::Nsb {
            for i in 0..xi.len() {
                assert!(
                    xi[i] >= lo[i] - 1e-9 && xi[i] <= hi[i] + 1e-9,
                    "ξ[{i}] = {} at {t}",
                    xi[i]
                );
            }
        }
        let phase = planner.phase();
        if phase == Phase::Steady && t > 2.0 {
            let sp = planner.mission().setpoint();
            let e = (0..3)
                .map(|i| (st.ee_position_w_m[i] - sp[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            max_hold_error = max_hold_error.max(e);
        }
        log.push((
            t,
            phase,
            out.status.ee_error_m,
            out.status.cog_shift_m,
            xi.clone(),
        ));
        qs.push(plant.q.clone());
        plant.apply(&xi, dt);
        if stop_at.is_some_and(|p| p == phase) {
            break;
        }
        k += 1;
    }
    Run {
        log,
        qs,
        setpoint: planner.mission().setpoint(),
        max_hold_error,
        plant,
    }
}

/// A command that sits on one bound and is on the opposite bound the next
/// cycle, or that jumps by more than half its range and straight back.
fn chattering(run: &Run, lo: &[f64], hi: &[f64]) -> Option<(f64, usize)> {
    for w in run.log.windows(3) {
        for i in 0..lo.len() {
            if lo[i] == hi[i] {
                continue;
            }
            let tol = 1e-6 * (hi[i] - lo[i]);
            let (a, b, c) = (w[0].4[i], w[1].4[i], w[2].4[i]);
            let at_lo = |v: f64| v <= lo[i] + tol;
            let at_hi = |v: f64| v >= hi[i] - tol;
            if (at_lo(a) && at_hi(b)) || (at_hi(a) && at_lo(b)) {
                return Some((w[1].0, i));
            }
            let half = 0.5 * (hi[i] - lo[i]);
            let (d1, d2) = (b - a, c - b);
            if d1.abs() > half && d2.abs() > half && d1 * d2 < 0.0 {
                return Some((w[1].0, i));
            }
        }
    }
    None
}

#[test]
fn steady_phase_centres_the_cog_while_the_ee_holds() {
    let r = run(PlannerMode::Paper, 9.9, None);
    let last = r.log.last().unwrap();
    assert!(r.log.iter().all(|l| l.1 == Phase::Steady));
    let start_shift = r.log[0].3;
    eprintln!(
        "cog shift {start_shift:.4} -> {:.5} m, hold error max {:.5} m, q {:?}",
        last.3, r.max_hold_error, r.plant.q
    );
    assert!(start_shift > 0.15);
    assert!(
        last.3 < 0.005,
        "cog shift {} m after the steady phase",
        last.3
    );
    assert!(
        r.max_hold_error < 0.01,
        "EE left its setpoint by {} m",
        r.max_hold_error
    );
    let (lo, hi) = Airframe::paper().xi_bounds();
    assert_eq!(chattering(&r, &lo, &hi), None);
    // The arm went down (q2 > 0), the physical way out of the stretched pose.
    assert!(r.plant.q[1] > 0.5);
    let _ = r.setpoint;
}

#[test]
fn approach_reaches_the_moving_target() {
    let r = run(PlannerMode::Paper, 30.0, Some(Phase::Grasp));
    let (lo, hi) = Airframe::paper().xi_bounds();
    let approach: Vec<_> = r.log.iter().filter(|l| l.1 == Phase::Approach).collect();
    assert!(!approach.is_empty(), "the approach never started");
    let t0 = approach[0].0;
    assert!((10.0..10.5).contains(&t0), "approach started at {t0} s");
    let best = approach.iter().map(|l| l.2).fold(f64::INFINITY, f64::min);
    let last = r.log.last().unwrap();
    eprintln!(
        "approach from {t0:.2} s, grasp at {:.2} s, best error {best:.4} m",
        last.0
    );
    assert_eq!(
        last.1,
        Phase::Grasp,
        "no grasp within 30 s (best error {best} m)"
    );
    assert!(best < 0.02);
    assert_eq!(chattering(&r, &lo, &hi), None);
    // The arm stays down, and the soft limits hold within a small excursion.
    let a = Airframe::paper();
    for (l, q) in r.log.iter().zip(&r.qs) {
        if l.1 != Phase::Steady {
            assert!(q[1] > 0.3, "q2 = {} at {} s", q[1], l.0);
        }
        for (j, joint) in a.arm.joints.iter().enumerate() {
            assert!(
                q[j] >= joint.limit_rad[0] - 0.02 && q[j] <= joint.limit_rad[1] + 0.02,
                "q{} = {} at {} s",
                j + 1,
                q[j],
                l.0
            );
        }
    }
}

#[test]
fn hard_limit_mode_runs_the_whole_mission_inside_the_limits() {
    let r = run(PlannerMode::HardLimits, 32.0, None);
    let (lo, hi) = Airframe::paper().xi_bounds();
    assert_eq!(r.log.last().unwrap().1, Phase::Hold);
    assert_eq!(chattering(&r, &lo, &hi), None);
    let a = Airframe::paper();
    for q in &r.qs {
        for (j, joint) in a.arm.joints.iter().enumerate() {
            assert!(q[j] >= joint.limit_rad[0] - 1e-9 && q[j] <= joint.limit_rad[1] + 1e-9);
        }
    }
    // Holding: the EE stays at the raised grasp pose.
    assert!(r.log.last().unwrap().2 < 0.005);
}
