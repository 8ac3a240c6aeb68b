//! The paper's three tasks as an HQP problem (Eq. 7–18), with the box of
//! ξ_c and, in hard-limit mode, position-dependent joint-rate bounds.

use std::f64::consts::PI;

use hqp::{Inequality, Level, Problem};
use nalgebra::{DMatrix, DVector};
use uam_config::PlannerMode;
use uam_kinematics::frames::wrap_angle;
use uam_kinematics::{
    BodyPose, EulerInverseSettings, EvalWorkspace, ModelSnapshot, ee_desired_rate, evaluate_into,
    joint_limit_rate_bounds,
};
use uam_msgs::UamState;

use crate::PlannerError;
use crate::mission::Goal;
use crate::params::PlannerParams;

/// The problem of one cycle and the task values that go into the status.
#[derive(Debug, Clone)]
pub struct Tasks {
    /// Box and the three levels.
    pub problem: Problem,
    /// `σ_L` (Eq. 9).
    pub sigma_l: f64,
    /// `σ_G` (Eq. 15), m².
    pub sigma_g: f64,
    /// The EE Euler map was near singular (damped inverse used).
    pub near_singular: bool,
}

/// The ZYX triple of an attitude whose yaw is nearer `yaw_ref`, and whether
/// it is the non-principal one.
pub fn branch_near(rpy: [f64; 3], yaw_ref: f64) -> ([f64; 3], bool) {
    let other = [
        wrap_angle(rpy[0] + PI),
        wrap_angle(PI - rpy[1]),
        wrap_angle(rpy[2] + PI),
    ];
    if wrap_angle(yaw_ref - other[2]).abs() < wrap_angle(yaw_ref - rpy[2]).abs() {
        (other, true)
    } else {
        (rpy, false)
    }
}

/// Level 2, joint-limit avoidance, as rate bounds of priority 2:
/// `(K2/2)(q̲ − q) ≤ q̇ ≤ (K2/2)(q̄ − q)` for every free joint.
///
/// Outside a limit this is the paper's Eq. 12 per joint (`σ̇_L = −K2 σ_L`
/// gives `ė = −(K2/2) e` for an excursion `e`); inside, it brakes the
/// approach to the limit instead of being zero. The paper's form, a row
/// that appears the moment a joint crosses its limit, changes the answer
/// discontinuously and makes the joint rate flip on every cycle while a
/// lower level pushes the joint outward; these bounds change continuously
/// with `q`. Level 1 still outranks them (soft limits).
fn limit_rows(p: &PlannerParams, q: &[f64], free: &[usize], out: &mut Level) {
    let nv = p.n_vars();
    let m = free.len();
    let half = 0.5 * p.k2;
    shape(&mut out.a, 0, nv, 0);
    resize(&mut out.b, 0, 0);
    let ineq = out.ineq.get_or_insert_with(|| Inequality {
        c: DMatrix::zeros(m, nv),
        lower: DVector::zeros(m),
        upper: DVector::zeros(m),
    });
    let cap = p.model.n_joints();
    shape(&mut ineq.c, m, nv, cap);
    resize(&mut ineq.lower, m, cap);
    resize(&mut ineq.upper, m, cap);
    for (r, &j) in free.iter().enumerate() {
        ineq.c[(r, 4 + j)] = 1.0;
        ineq.lower[r] = half * (p.q_min[j] - q[j]);
        ineq.upper[r] = half * (p.q_max[j] - q[j]);
    }
}

/// Gives `m` the shape `rows × cols`, zeroed. Its storage is reused: it is
/// allocated only when it first grows beyond `cap_rows × cols`, so that a
/// change in the number of rows (a phase that tracks other rows) does not
/// allocate.
fn shape(m: &mut DMatrix<f64>, rows: usize, cols: usize, cap_rows: usize) {
    if m.shape() == (rows, cols) {
        m.fill(0.0);
        return;
    }
    let mut v: Vec<f64> = std::mem::replace(m, DMatrix::zeros(0, 0)).data.into();
    v.clear();
    v.reserve(cap_rows.max(rows) * cols);
    v.resize(rows * cols, 0.0);
    *m = DMatrix::from_vec(rows, cols, v);
}

/// Gives `v` the length `n`, zeroed, reusing its storage as [`shape`] does.
fn resize(v: &mut DVector<f64>, n: usize, cap: usize) {
    if v.len() == n {
        v.fill(0.0);
        return;
    }
    let mut d: Vec<f64> = std::mem::replace(v, DVector::zeros(0)).data.into();
    d.clear();
    d.reserve(cap.max(n));
    d.resize(n, 0.0);
    *v = DVector::from_vec(d);
}

/// Share of the body's velocity bounds the EE position rate may ask for.
const POSITION_RATE_SHARE: f64 = 0.9;

/// Scales the position part of the desired EE rate (keeping its direction)
/// so that the body alone could provide it. Far from the target, Eq. 8 asks
/// for more than the body's bounds; level 1 would then stretch the arm
/// toward the target with every joint, leaving nothing to the lower levels
/// and ending in whichever posture the stretch left (up or down).
pub fn limit_position_rate(xdot_d: &mut [f64; 6], lower: &[f64], upper: &[f64]) {
    let mut ratio = 1.0_f64;
    for i in 0..3 {
        let v = xdot_d[i];
        let bound = if v >= 0.0 { upper[i] } else { -lower[i] };
        let cap = POSITION_RATE_SHARE * bound.max(0.0);
        if v.abs() > cap {
            ratio = ratio.min(if cap > 0.0 { cap / v.abs() } else { 0.0 });
        }
    }
    for v in xdot_d.iter_mut().take(3) {
        *v *= ratio;
    }
}

fn row_is_zero(m: &DMatrix<f64>, i: usize) -> bool {
    m.row(i).iter().all(|v| *v == 0.0)
}

/// Below this `|cos θ|` of the EE pitch the yaw row is the EE's world yaw
/// rate alone, with no error feedback (pitch beyond about ±84°).
pub const YAW_FADE_COS_LOW: f64 = 0.1;
/// Above this `|cos θ|` the yaw row is the paper's ZYX yaw rate (pitch
/// within about ±72.5°).
pub const YAW_FADE_COS_HIGH: f64 = 0.3;

/// Weight of the ZYX yaw row against the world yaw rate: 1 away from the
/// Euler singularity, 0 at it, smooth (C¹) in between.
pub fn yaw_row_weight(cos_pitch: f64) -> f64 {
    let x = ((cos_pitch.abs() - YAW_FADE_COS_LOW) / (YAW_FADE_COS_HIGH - YAW_FADE_COS_LOW))
        .clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Builds the cycle's problem. The body is planned level (φ_b = θ_b = 0,
/// paper IV-A); the EE error uses the measured EE pose of the state.
///
/// A control loop keeps a [`TaskBuilder`] instead, which reuses its buffers.
pub fn build(p: &PlannerParams, s: &UamState, goal: &Goal) -> Result<Tasks, PlannerError> {
    let mut b = TaskBuilder::default();
    b.evaluate(p, s)?;
    Ok(b.assemble(p, s, goal)?.clone())
}

/// The buffers of one control loop's [`build`]: the model evaluation, the
/// problem's matrices and the index lists, reused from cycle to cycle, so
/// that a cycle does not allocate once the sizes have been seen (a change
/// of phase that changes the number of tracked rows allocates once).
#[derive(Debug, Clone)]
pub struct TaskBuilder {
    ws: EvalWorkspace,
    snap: ModelSnapshot,
    rows: Vec<usize>,
    free: Vec<usize>,
    tasks: Tasks,
}

impl Default for TaskBuilder {
    fn default() -> Self {
        let empty = || Level::new(DMatrix::zeros(0, 0), DVector::zeros(0));
        Self {
            ws: EvalWorkspace::default(),
            snap: ModelSnapshot::default(),
            rows: Vec::with_capacity(6),
            free: Vec::new(),
            tasks: Tasks {
                problem: Problem {
                    n: 0,
                    lower: DVector::zeros(0),
                    upper: DVector::zeros(0),
                    levels: vec![empty(), empty(), empty()],
                },
                sigma_l: 0.0,
                sigma_g: 0.0,
                near_singular: false,
            },
        }
    }
}

impl TaskBuilder {
    /// The model stage: FK, the EE Jacobians, `σ_L`/`J_L` and `σ_G`/`J_G` at
    /// the state's joints, with the body planned level.
    pub fn evaluate(&mut self, p: &PlannerParams, s: &UamState) -> Result<(), PlannerError> {
        let n = p.model.n_joints();
        let q = &s.q_rad[..n];
        let body = BodyPose::level(s.body_position_w_m, s.body_rpy_rad[2]);
        evaluate_into(
            &p.model,
            &body,
            q,
            &p.q_min,
            &p.q_max,
            &EulerInverseSettings::default(),
            &mut self.ws,
            &mut self.snap,
        )?;
        Ok(())
    }

    /// The task assembly stage, on the model of the last
    /// [`TaskBuilder::evaluate`] of the same state: the box and the levels.
    pub fn assemble(
        &mut self,
        p: &PlannerParams,
        s: &UamState,
        goal: &Goal,
    ) -> Result<&Tasks, PlannerError> {
        let n = p.model.n_joints();
        let nv = p.n_vars();
        let q = &s.q_rad[..n];
        let snap = &self.snap;
        let t = &mut self.tasks;
        t.problem.n = nv;
        let [l1, l2, l3] = t.problem.levels.as_mut_slice() else {
            unreachable!("three levels");
        };
        let lower = &mut t.problem.lower;
        let upper = &mut t.problem.upper;

        // Box, and in hard-limit mode the joint-rate bounds of the next period.
        if lower.len() != nv {
            *lower = DVector::zeros(nv);
            *upper = DVector::zeros(nv);
        }
        lower.as_mut_slice().copy_from_slice(&p.xi_lower);
        upper.as_mut_slice().copy_from_slice(&p.xi_upper);
        if p.mode == PlannerMode::HardLimits {
            let b = joint_limit_rate_bounds(
                q,
                &p.q_min,
                &p.q_max,
                &p.xi_lower[4..],
                &p.xi_upper[4..],
                p.period_s,
                p.hard_limit_gain,
            )?;
            for j in 0..n {
                lower[4 + j] = b.lower[j];
                upper[4 + j] = b.upper[j];
            }
        }
        // A nearly closed interval is a fixed variable, not a sliver of a box.
        for i in 0..nv {
            if upper[i] - lower[i] < 1e-9 {
                let m = 0.5 * (upper[i] + lower[i]);
                lower[i] = m;
                upper[i] = m;
            }
        }
        self.free.clear();
        self.free
            .extend((0..n).filter(|&j| lower[4 + j] < upper[4 + j]));
        let free = &self.free[..];

        // Level 1: EE tracking (Eq. 7–8) on the phase's rows, all-zero rows dropped.
        // Each attitude has two ZYX triples, (φ, θ, ψ) and (φ+π, π−θ, ψ+π); the
        // principal one (|θ| ≤ π/2) flips the yaw by π when the EE pitches past
        // vertical. Use the triple whose yaw is nearer the target's, for the
        // error and for the Jacobian rows (θ̇ changes sign on the other branch).
        let target_yaw = goal.x_t[5];
        let (rpy, _) = branch_near(s.ee_rpy_rad, target_yaw);
        let (_, jac_other) = branch_near(
            [snap.ee.ee_pose[3], snap.ee.ee_pose[4], snap.ee.ee_pose[5]],
            target_yaw,
        );
        let x_e = [
            s.ee_position_w_m[0],
            s.ee_position_w_m[1],
            s.ee_position_w_m[2],
            rpy[0],
            rpy[1],
            rpy[2],
        ];
        let mut xdot_d = ee_desired_rate(&goal.x_t, &goal.xdot_t, &x_e, &p.k1);
        limit_position_rate(&mut xdot_d, &p.xi_lower, &p.xi_upper);
        self.rows.clear();
        self.rows
            .extend((0..6).filter(|&i| goal.rows[i] && !row_is_zero(&snap.ee.j_c, i)));
        let rows = &self.rows[..];
        // Near EE pitch ±90° the ZYX yaw is not defined (only φ − ψ or φ + ψ
        // is) and its rate row couples the joints through tan θ: the yaw row
        // fades into the EE's world yaw rate ω_z, and its error feedback fades
        // out, so that the heading is held where it cannot be measured.
        let w = yaw_row_weight(snap.ee.ee_cos_pitch);
        shape(&mut l1.a, rows.len(), nv, 6);
        resize(&mut l1.b, rows.len(), 6);
        l1.ineq = None;
        for (r, &row) in rows.iter().enumerate() {
            for c in 0..nv {
                let v = snap.ee.j_c[(row, c)];
                l1.a[(r, c)] = match row {
                    4 if jac_other => -v,
                    5 => w * v + (1.0 - w) * snap.ee.twist_c[(5, c)],
                    _ => v,
                };
            }
            l1.b[r] = match row {
                5 => goal.xdot_t[5] + w * (xdot_d[5] - goal.xdot_t[5]),
                i => xdot_d[i],
            };
        }

        match p.mode {
            PlannerMode::Paper | PlannerMode::HardLimits => limit_rows(p, q, free, l2),
            PlannerMode::Weighted | PlannerMode::Nsb => {
                // The baselines take Eq. 12 literally: one row, zero inside the limits.
                l2.ineq = None;
                if snap.j_l.iter().any(|v| *v != 0.0) {
                    shape(&mut l2.a, 1, nv, 1);
                    resize(&mut l2.b, 1, 1);
                    for c in 0..nv {
                        l2.a[(0, c)] = snap.j_l[c];
                    }
                    l2.b[0] = -p.k2 * snap.sigma_l;
                } else {
                    shape(&mut l2.a, 0, nv, 1);
                    resize(&mut l2.b, 0, 1);
                }
            }
        }

        // Level 3: CoG alignment (Eq. 13–18), σ̇_G = −K3 σ_G, with the desired
        // rate damped below the knee (× σ_G/(σ_G + knee)). The row is scaled to
        // the CoG offset d = √σ_G (ḋ = J_G ξ / 2d), which keeps its size near the
        // minimum, where J_G itself vanishes; the joints are damped toward
        // the preferred posture, so that where the offset cannot change within
        // the higher levels' freedom they neither run to a bound nor pick a side
        // by numerical noise.
        let sigma_g = snap.cog.sigma_g;
        let scale = 1.0 / (2.0 * (sigma_g + p.cog_norm_m2).sqrt());
        let m3 = 1 + free.len();
        shape(&mut l3.a, m3, nv, 1 + n);
        resize(&mut l3.b, m3, 1 + n);
        l3.ineq = None;
        for c in 0..nv {
            l3.a[(0, c)] = snap.cog.j_g[c] * scale;
        }
        l3.b[0] = -p.k3 * sigma_g * sigma_g / (sigma_g + p.cog_knee_m2) * scale;
        for (r, &j) in free.iter().enumerate() {
            let u = (p.posture_gain * (p.preferred_q[j] - q[j])).clamp(lower[4 + j], upper[4 + j]);
            l3.a[(1 + r, 4 + j)] = p.cog_damping;
            l3.b[1 + r] = p.cog_damping * u;
        }

        t.problem.validate()?;
        t.sigma_l = snap.sigma_l;
        t.sigma_g = sigma_g;
        t.near_singular = snap.ee.ee_euler_near_singular;
        Ok(t)
    }
}
