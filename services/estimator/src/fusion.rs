//! The estimator's core: mocap tracks, latest joint and autopilot states,
//! validity, and the fused [`UamState`].

use uam_config::Airframe;
use uam_kinematics::{BodyPose, UamModel, ee_pose_world};
use uam_msgs::{AutopilotState, JointState, MAX_JOINTS, MocapPose, UamState, invalid};

use crate::filter::{Track, TrackParams, Update};

/// Settings of the [`Estimator`].
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorParams {
    /// The body track.
    pub body: TrackParams,
    /// The target track.
    pub target: TrackParams,
    /// Mocap staleness timeout, ns.
    pub mocap_timeout_ns: u64,
    /// Joint-state staleness timeout, ns.
    pub joint_timeout_ns: u64,
    /// Autopilot staleness timeout, ns.
    pub autopilot_timeout_ns: u64,
}

fn ms_to_ns(ms: f64) -> u64 {
    (ms.max(0.0) * 1e6) as u64
}

impl EstimatorParams {
    /// The settings of an airframe: both tracks use its estimator noises and
    /// gate (the target its own acceleration noise); a track restarts after a
    /// gap longer than the mocap timeout.
    pub fn from_airframe(a: &Airframe) -> Self {
        let e = &a.estimator;
        let track = TrackParams {
            noise_m: e.mocap_noise_m,
            yaw_noise_rad: e.mocap_yaw_noise_rad,
            accel_noise_mps2: e.accel_noise_mps2,
            yaw_accel_noise_radps2: e.yaw_accel_noise_radps2,
            gate_m: e.gate_m,
            reset_after_outliers: e.reset_after_outliers,
            max_gap_s: a.timeouts.mocap_ms * 1e-3,
        };
        EstimatorParams {
            body: track,
            target: TrackParams {
                accel_noise_mps2: e.target_accel_noise_mps2,
                ..track
            },
            mocap_timeout_ns: ms_to_ns(a.timeouts.mocap_ms),
            joint_timeout_ns: ms_to_ns(a.timeouts.joint_state_ms),
            autopilot_timeout_ns: ms_to_ns(a.timeouts.autopilot_ms),
        }
    }
}

/// Counters of the estimator (published in its health).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Mocap samples rejected by the gate (body and target).
    pub outliers: u64,
    /// Inputs dropped because they held a non-finite number.
    pub non_finite: u64,
    /// States produced.
    pub states: u64,
    /// States produced with a fatal reason bit.
    pub invalid_states: u64,
    /// Inputs dropped because their stamp went backwards.
    pub out_of_order: u64,
    /// Mocap frames in which the rigid body was not tracked.
    pub untracked: u64,
    /// Track restarts after a gap or a run of outliers.
    pub resets: u64,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The last sample of one input and whether it was bad.
#[derive(Debug, Clone, Copy, Default)]
struct Latest<T> {
    msg: Option<T>,
    non_finite: bool,
}

/// Fuses the inputs into [`UamState`]s; one per body mocap sample.
#[derive(Debug, Clone)]
pub struct Estimator {
    params: EstimatorParams,
    model: UamModel,
    n_joints: usize,
    body: Track,
    target: Track,
    body_rp: [f64; 2],
    target_rp: [f64; 2],
    body_last_ns: Option<u64>,
    target_last_ns: Option<u64>,
    body_bad: bool,
    target_bad: bool,
    body_outlier: bool,
    target_outlier: bool,
    joints: Latest<JointState>,
    autopilot: Latest<AutopilotState>,
    /// Counters so far.
    pub counters: Counters,
}

impl Estimator {
    /// An estimator for the airframe's arm.
    pub fn new(params: EstimatorParams, model: UamModel) -> Self {
        Estimator {
            n_joints: model.n_joints().min(MAX_JOINTS),
            body: Track::new(params.body),
            target: Track::new(params.target),
            params,
            model,
            body_rp: [0.0; 2],
            target_rp: [0.0; 2],
            body_last_ns: None,
            target_last_ns: None,
            body_bad: false,
            target_bad: false,
            body_outlier: false,
            target_outlier: false,
            joints: Latest::default(),
            autopilot: Latest::default(),
            counters: Counters::default(),
        }
    }

    /// An estimator from an airframe.
    pub fn from_airframe(a: &Airframe) -> Self {
        Self::new(
            EstimatorParams::from_airframe(a),
            UamModel::from_airframe(a),
        )
    }

    /// Fuses a mocap sample into `track`. Returns (bad input, outlier).
    fn mocap(
        track: &mut Track,
        last_ns: &mut Option<u64>,
        rp: &mut [f64; 2],
        m: &MocapPose,
        c: &mut Counters,
    ) -> (bool, bool) {
        let t = m.header.stamp_ns;
        if last_ns.is_some_and(|l| t <= l) {
            c.out_of_order += 1;
            return (false, false);
        }
        *last_ns = Some(t);
        if m.tracked == 0 {
            c.untracked += 1;
            track.predict_to(t);
            return (false, false);
        }
        if !finite(&m.position_w_m) || !finite(&m.rpy_rad) {
            c.non_finite += 1;
            track.predict_to(t);
            return (true, false);
        }
        let resets = track.resets;
        let r = track.update(t, m.position_w_m, m.rpy_rad[2]);
        c.resets += track.resets - resets;
        match r {
            Update::Outlier => {
                c.outliers += 1;
                (false, true)
            }
            Update::Accepted | Update::Reset => {
                *rp = [m.rpy_rad[0], m.rpy_rad[1]];
                (false, false)
            }
        }
    }

    /// A target mocap sample.
    pub fn on_target(&mut self, m: &MocapPose) {
        (self.target_bad, self.target_outlier) = Self::mocap(
            &mut self.target,
            &mut self.target_last_ns,
            &mut self.target_rp,
            m,
            &mut self.counters,
        );
    }

    /// A joint state; a non-finite one is dropped (and flagged until the next good one).
    pub fn on_joints(&mut self, j: &JointState) {
        let n = (j.count as usize).min(MAX_JOINTS);
        if !finite(&j.q_rad[..n]) || !finite(&j.qdot_radps[..n]) {
            self.counters.non_finite += 1;
            self.joints.non_finite = true;
            return;
        }
        if let Some(prev) = &self.joints.msg
            && j.header.stamp_ns < prev.header.stamp_ns
        {
            self.counters.out_of_order += 1;
            return;
        }
        self.joints = Latest {
            msg: Some(*j),
            non_finite: false,
        };
    }

    /// An autopilot state; a non-finite attitude is dropped (the mocap
    /// attitude stands in until the next good one).
    pub fn on_autopilot(&mut self, a: &AutopilotState) {
        if !finite(&a.rpy_rad) || !finite(&a.angular_velocity_b_radps) {
            self.counters.non_finite += 1;
            self.autopilot.non_finite = true;
            return;
        }
        self.autopilot = Latest {
            msg: Some(*a),
            non_finite: false,
        };
    }

    fn fresh(stamp: Option<u64>, now: u64, timeout: u64) -> bool {
        stamp.is_some_and(|s| now.saturating_sub(s) <= timeout)
    }

    /// A body mocap sample: fuses it and returns the state at its stamp.
    /// `now_ns` is the service clock at reception, for staleness.
    pub fn on_body(&mut self, m: &MocapPose, now_ns: u64) -> UamState {
        (self.body_bad, self.body_outlier) = Self::mocap(
            &mut self.body,
            &mut self.body_last_ns,
            &mut self.body_rp,
            m,
            &mut self.counters,
        );
        self.state_at(
            m.header.stamp_ns.max(self.body_last_ns.unwrap_or(0)),
            now_ns,
        )
    }

    /// The fused state at sample time `t_ns`, judged for staleness at `now_ns`.
    pub fn state_at(&mut self, t_ns: u64, now_ns: u64) -> UamState {
        let p = &self.params;
        let mut reasons = 0u64;
        let mut s = UamState::default();
        s.header.stamp_ns = t_ns;

        if !Self::fresh(self.body.last_accepted_ns(), now_ns, p.mocap_timeout_ns) {
            reasons |= invalid::BODY_STALE;
        }
        if !Self::fresh(self.target.last_accepted_ns(), now_ns, p.mocap_timeout_ns) {
            reasons |= invalid::TARGET_STALE;
        }
        if self.body_bad || self.target_bad || self.joints.non_finite {
            reasons |= invalid::NON_FINITE;
        }
        if self.body_outlier {
            reasons |= invalid::BODY_OUTLIER;
        }
        if self.target_outlier {
            reasons |= invalid::TARGET_OUTLIER;
        }

        // Attitude: roll and pitch from the autopilot while fresh, else mocap.
        let ap = self.autopilot.msg.filter(|a| {
            a.attitude_valid != 0
                && Self::fresh(Some(a.header.stamp_ns), now_ns, p.autopilot_timeout_ns)
        });
        if ap.is_none() {
            reasons |= invalid::AUTOPILOT_STALE;
        }
        let rp = ap.map_or(self.body_rp, |a| [a.rpy_rad[0], a.rpy_rad[1]]);

        self.body.predict_to(t_ns);
        if let Some(b) = self.body.estimate() {
            s.body_position_w_m = b.position;
            s.body_velocity_w_mps = b.velocity;
            s.body_rpy_rad = [rp[0], rp[1], b.yaw];
            s.body_yaw_rate_radps = b.yaw_rate;
        }
        if let Some(t) = self.target.estimate_at(t_ns) {
            s.target_position_w_m = t.position;
            s.target_velocity_w_mps = t.velocity;
            s.target_rpy_rad = [self.target_rp[0], self.target_rp[1], t.yaw];
            s.target_yaw_rate_radps = t.yaw_rate;
        }

        let n = self.n_joints;
        match &self.joints.msg {
            Some(j) if Self::fresh(Some(j.header.stamp_ns), now_ns, p.joint_timeout_ns) => {
                if (j.count as usize) < n {
                    reasons |= invalid::JOINT_COUNT;
                }
            }
            _ => reasons |= invalid::JOINTS_STALE,
        }
        if let Some(j) = &self.joints.msg {
            let m = (j.count as usize).min(n);
            s.joint_count = n as u64;
            s.q_rad[..m].copy_from_slice(&j.q_rad[..m]);
            s.qdot_radps[..m].copy_from_slice(&j.qdot_radps[..m]);
            s.gripper_closed = j.gripper_closed;
        }
        if self.body.initialised() && self.joints.msg.is_some() {
            let body = BodyPose {
                position: s.body_position_w_m,
                rpy: s.body_rpy_rad,
            };
            match ee_pose_world(&self.model, &body, &s.q_rad[..n]) {
                Ok(x) => {
                    s.ee_position_w_m = [x[0], x[1], x[2]];
                    s.ee_rpy_rad = [x[3], x[4], x[5]];
                }
                Err(_) => reasons |= invalid::NON_FINITE,
            }
        }

        s.outliers_rejected = self.counters.outliers;
        s.invalid_reasons = reasons;
        s.valid = u64::from(reasons & invalid::FATAL == 0);
        self.counters.states += 1;
        if s.valid == 0 {
            self.counters.invalid_states += 1;
        }
        s
    }
}
