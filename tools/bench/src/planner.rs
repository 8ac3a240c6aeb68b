//! Where the planner's cycle goes, stage by stage: the paper's mission on a
//! kinematic plant (the body and the joints integrate the references), the
//! planner in this process, its input and outputs over real iceoryx2 topics
//! of a private prefix.
//!
//! Per cycle: `receive` (the `state` sample taken from the subscriber),
//! the planner's own stages ([`uam_planner::StageTimes`]: `decode`,
//! `model`, `tasks`, `solve`, `checks`), `publish` (the body, joint, gripper
//! and status messages sent), `step` (the planner's whole step) and
//! `cycle` (receive to the last publish).
//!
//! Two runs: `paced` at the stack's mocap rate (120 Hz, the process sleeps
//! between cycles as the service does, so caches and branch predictors go
//! cold) and `hot` (back to back, as a micro-benchmark loop).

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use uam_config::{Airframe, FromAirframe, Scenario};
use uam_kinematics::{BodyPose, UamModel, ee_pose_world};
use uam_msgs::{UamState, topics};
use uam_planner::Planner;
use uam_runtime::Ipc;
use uam_stats::quantile;

/// The mocap rate the paced run follows, Hz.
pub const PACED_HZ: f64 = 120.0;

/// The stages, in table order.
pub const STAGES: [&str; 9] = [
    "receive", "decode", "model", "tasks", "solve", "checks", "publish", "step", "cycle",
];

/// One row of the planner stage table.
#[derive(Debug, Clone)]
pub struct StageRow {
    /// `paced` or `hot`.
    pub run: &'static str,
    /// One of [`STAGES`].
    pub stage: &'static str,
    /// Cycles measured.
    pub cycles: usize,
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// 99.9th percentile, µs.
    pub p999_us: f64,
    /// Maximum, µs.
    pub max_us: f64,
}

/// The kinematic plant: an ideal estimator's states of a body and arm that
/// follow the references exactly.
struct Plant {
    model: UamModel,
    body: [f64; 3],
    yaw: f64,
    q: Vec<f64>,
    scenario: Scenario,
}

impl Plant {
    fn new(a: &Airframe, s: &Scenario) -> Self {
        Plant {
            model: UamModel::from_airframe(a),
            body: s.sim.initial.body_position_w_m,
            yaw: s.sim.initial.body_yaw_rad,
            q: s.sim.initial.q_rad.clone(),
            scenario: s.clone(),
        }
    }

    fn state(&self, t_ns: u64) -> Result<UamState> {
        let t = t_ns as f64 * 1e-9;
        let mut s = UamState {
            valid: 1,
            body_position_w_m: self.body,
            body_rpy_rad: [0.0, 0.0, self.yaw],
            joint_count: self.q.len() as u64,
            ..Default::default()
        };
        s.header.stamp_ns = t_ns;
        s.q_rad[..self.q.len()].copy_from_slice(&self.q);
        let x = ee_pose_world(&self.model, &BodyPose::level(self.body, self.yaw), &self.q)?;
        s.ee_position_w_m = [x[0], x[1], x[2]];
        s.ee_rpy_rad = [x[3], x[4], x[5]];
        // The target: at rest, then a ramp to the platform velocity.
        let tg = &self.scenario.sim.target;
        let tau = (t - tg.start_s).max(0.0);
        let ramp = tg.ramp_s.max(1e-9);
        let (dist, frac) = if tau < ramp {
            (0.5 * tau * tau / ramp, tau / ramp)
        } else {
            (tau - 0.5 * ramp, 1.0)
        };
        s.target_position_w_m = [0, 1, 2].map(|i| tg.position_w_m[i] + tg.velocity_w_mps[i] * dist);
        s.target_velocity_w_mps = tg.velocity_w_mps.map(|v| v * frac);
        Ok(s)
    }

    fn apply(&mut self, v: [f64; 3], yaw_rate: f64, qdot: &[f64], dt: f64) {
        for (b, v) in self.body.iter_mut().zip(v) {
            *b += v * dt;
        }
        self.yaw += yaw_rate * dt;
        for (q, qd) in self.q.iter_mut().zip(qdot) {
            *q += qd * dt;
        }
    }
}

/// Runs both runs; `quick` measures fewer cycles.
pub fn run(quick: bool) -> Result<Vec<StageRow>> {
    let cycles = if quick { 600 } else { 3000 };
    let mut rows = Vec::new();
    rows.extend(one_run("paced", Some(PACED_HZ), cycles)?);
    rows.extend(one_run("hot", None, cycles)?);
    Ok(rows)
}

fn us(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

fn one_run(name: &'static str, rate_hz: Option<f64>, cycles: usize) -> Result<Vec<StageRow>> {
    let a = Airframe::paper();
    let s = Scenario::paper(Some(&a)).context("paper scenario")?;
    let mut planner = Planner::from_config(&a, &s.mission).context("planner")?;
    let mut plant = Plant::new(&a, &s);
    let prefix = format!(
        "uam-bench-planner-{}-{}",
        std::process::id(),
        uam_stats::unique()
    );
    let ipc = Ipc::new("uam-bench-planner", &prefix)?;
    let mut state_pub = ipc.publisher(&topics::STATE)?;
    let states = ipc.subscriber(&topics::STATE)?;
    let mut body_pub = ipc.publisher(&topics::PLAN_BODY_VELOCITY)?;
    let mut joint_pub = ipc.publisher(&topics::PLAN_JOINT_VELOCITY)?;
    let mut gripper_pub = ipc.publisher(&topics::PLAN_GRIPPER)?;
    let mut status_pub = ipc.publisher(&topics::PLAN_STATUS)?;
    // The mission's clock: the paced rate, also in the hot run.
    let dt = 1.0 / PACED_HZ;
    let warm_up = 120;
    let mut samples: Vec<Vec<f64>> = vec![Vec::with_capacity(cycles); STAGES.len()];
    let mut next = Instant::now();
    let n = plant.q.len();
    for k in 0..warm_up + cycles {
        let t_ns = (k as f64 * dt * 1e9) as u64;
        let st = plant.state(t_ns)?;
        if let Some(hz) = rate_hz {
            next += Duration::from_secs_f64(1.0 / hz);
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
        }
        state_pub.publish(st)?;
        let t0 = Instant::now();
        let r = states
            .receive()
            .context("the state sent was not received")?;
        let t1 = Instant::now();
        let out = planner.step(&r.msg, t_ns);
        let t2 = Instant::now();
        let stages = planner.last_stages();
        if let Some(b) = out.body {
            body_pub.publish(b)?;
        }
        if let Some(j) = out.joints {
            joint_pub.publish(j)?;
        }
        if let Some(g) = out.gripper {
            gripper_pub.publish(g)?;
        }
        status_pub.publish(out.status)?;
        let t3 = Instant::now();
        if let (Some(b), Some(j)) = (out.body, out.joints) {
            plant.apply(b.velocity_w_mps, b.yaw_rate_radps, &j.qdot_radps[..n], dt);
        }
        if k < warm_up {
            continue;
        }
        let ns = |v: u64| v as f64 * 1e-3;
        let values = [
            us(t1 - t0),
            ns(stages.decode_ns),
            ns(stages.model_ns),
            ns(stages.tasks_ns),
            ns(stages.solve_ns),
            ns(stages.checks_ns),
            us(t3 - t2),
            us(t2 - t1),
            us(t3 - t0),
        ];
        for (s, v) in samples.iter_mut().zip(values) {
            s.push(v);
        }
    }
    Ok(STAGES
        .iter()
        .zip(samples.iter_mut())
        .map(|(stage, v)| {
            v.sort_by(f64::total_cmp);
            StageRow {
                run: name,
                stage,
                cycles: v.len(),
                p50_us: quantile(v, 0.5),
                p99_us: quantile(v, 0.99),
                p999_us: quantile(v, 0.999),
                max_us: v.last().copied().unwrap_or(0.0),
            }
        })
        .collect())
}

/// The table: one line per run and stage, µs.
pub fn table(rows: &[StageRow]) -> String {
    let mut s = format!(
        "{:<6} {:<8} {:>7} {:>8} {:>8} {:>8} {:>8}\n",
        "run", "stage", "cycles", "p50", "p99", "p999", "max"
    );
    for r in rows {
        s.push_str(&format!(
            "{:<6} {:<8} {:>7} {:>8.2} {:>8.2} {:>8.2} {:>8.2}\n",
            r.run, r.stage, r.cycles, r.p50_us, r.p99_us, r.p999_us, r.max_us
        ));
    }
    s
}

/// CSV of the table.
pub fn csv(rows: &[StageRow]) -> String {
    let mut s = String::from("run,stage,cycles,p50_us,p99_us,p999_us,max_us\n");
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{:.3},{:.3},{:.3},{:.3}\n",
            r.run, r.stage, r.cycles, r.p50_us, r.p99_us, r.p999_us, r.max_us
        ));
    }
    s
}
