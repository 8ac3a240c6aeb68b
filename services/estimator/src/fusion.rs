//! The estimator's core: mocap tracks, latest joint and autopilot states,
//! validity, and the fused [`UamState`].

use uam_config::{Airframe, FromAirframe};
use uam_kinematics::{BodyPose, UamModel, ee_pose_world};
use uam_msgs::stamp;
use uam_msgs::{
    AutopilotState, InvalidReasons, JointState, MAX_JOINTS, MocapPose, ServiceState, UamState,
};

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
    /// How long a joint stays live after the last joint state in which its
    /// servo answered (`servo_ok_mask`), ns: a few bus cycles.
    pub servo_live_budget_ns: u64,
    /// Autopilot staleness timeout, ns.
    pub autopilot_timeout_ns: u64,
}

fn ms_to_ns(ms: f64) -> u64 {
    (ms.max(0.0) * 1e6) as u64
}

/// Bus cycles a joint may miss before the state is invalid.
pub const SERVO_MISSED_CYCLES: f64 = 3.5;

/// [`SERVO_MISSED_CYCLES`] of an arm bus at `rate_hz`, ns (35 ms at 100 Hz).
fn servo_live_budget_ns(rate_hz: f64) -> u64 {
    let hz = if rate_hz.is_finite() && rate_hz > 0.0 {
        rate_hz
    } else {
        100.0
    };
    (SERVO_MISSED_CYCLES / hz * 1e9) as u64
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
            servo_live_budget_ns: servo_live_budget_ns(a.arm.bus.rate_hz),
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
    /// Inputs dropped because their stamp was more than
    /// [`stamp::FUTURE_MARGIN_NS`] ahead of the estimator's clock.
    pub future: u64,
}

impl Counters {
    /// The health counters (`health/estimator`): these counters but
    /// `states`, and `no_clock`, the body samples the binary dropped before
    /// the service clock ran.
    pub fn health(&self, no_clock: u64) -> uam_msgs::counters::Estimator {
        uam_msgs::counters::Estimator {
            outliers: self.outliers,
            non_finite: self.non_finite,
            future: self.future,
            invalid_states: self.invalid_states,
            out_of_order: self.out_of_order,
            untracked: self.untracked,
            resets: self.resets,
            no_clock,
        }
    }
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The last sample of one input and whether it was bad.
#[derive(Debug, Clone, Copy, Default)]
struct Latest<T> {
    msg: Option<T>,
    non_finite: bool,
    /// The last sample was stamped in the future and dropped.
    future: bool,
}

/// True (and counted) when `stamp_ns` is more than the margin ahead of `now_ns`.
fn future(stamp_ns: u64, now_ns: u64, c: &mut Counters) -> bool {
    let f = stamp::check(stamp_ns, now_ns, u64::MAX).is_future();
    if f {
        c.future += 1;
    }
    f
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
    body_future: bool,
    target_future: bool,
    /// Service clock at the last body mocap message, whatever it held.
    body_rx_ns: Option<u64>,
    /// Target minus EE position at the last state with a fresh target.
    target_from_ee: Option<[f64; 3]>,
    last_reasons: Option<InvalidReasons>,
    joints: Latest<JointState>,
    /// Per joint: the stamp of the last joint state in which its servo answered.
    joint_live_ns: [Option<u64>; MAX_JOINTS],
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
            body_future: false,
            target_future: false,
            body_rx_ns: None,
            target_from_ee: None,
            last_reasons: None,
            joints: Latest::default(),
            joint_live_ns: [None; MAX_JOINTS],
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

    /// Fuses a mocap sample into `track`. Returns (bad input, outlier,
    /// future stamp). A future-stamped sample is dropped before anything
    /// else, so that it never becomes the latest stamp later, correct
    /// samples are compared against.
    fn mocap(
        track: &mut Track,
        last_ns: &mut Option<u64>,
        rp: &mut [f64; 2],
        m: &MocapPose,
        now_ns: u64,
        c: &mut Counters,
    ) -> (bool, bool, bool) {
        let t = m.header.stamp_ns;
        if future(t, now_ns, c) {
            return (false, false, true);
        }
        let (bad, outlier) = Self::fuse(track, last_ns, rp, m, c);
        (bad, outlier, false)
    }

    fn fuse(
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

    /// A target mocap sample, received at `now_ns` in the service clock.
    pub fn on_target(&mut self, m: &MocapPose, now_ns: u64) {
        (self.target_bad, self.target_outlier, self.target_future) = Self::mocap(
            &mut self.target,
            &mut self.target_last_ns,
            &mut self.target_rp,
            m,
            now_ns,
            &mut self.counters,
        );
    }

    /// A joint state, received at `now_ns` in the service clock; a
    /// non-finite or future-stamped one is dropped (and flagged until the
    /// next good one).
    pub fn on_joints(&mut self, j: &JointState, now_ns: u64) {
        if future(j.header.stamp_ns, now_ns, &mut self.counters) {
            self.joints.future = true;
            return;
        }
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
        for (i, live) in self.joint_live_ns.iter_mut().enumerate().take(n) {
            if j.servo_ok_mask & (1 << i) != 0 {
                *live = Some(j.header.stamp_ns);
            }
        }
        self.joints = Latest {
            msg: Some(*j),
            non_finite: false,
            future: false,
        };
    }

    /// An autopilot state, received at `now_ns` in the service clock; a
    /// non-finite attitude or a future stamp is dropped (the mocap attitude
    /// stands in until the next good one).
    pub fn on_autopilot(&mut self, a: &AutopilotState, now_ns: u64) {
        if future(a.header.stamp_ns, now_ns, &mut self.counters) {
            self.autopilot.future = true;
            return;
        }
        if !finite(&a.rpy_rad) || !finite(&a.angular_velocity_b_radps) {
            self.counters.non_finite += 1;
            self.autopilot.non_finite = true;
            return;
        }
        self.autopilot = Latest {
            msg: Some(*a),
            non_finite: false,
            future: false,
        };
    }

    /// The shared stamp rule: fresh within `timeout` (a stamp up to the
    /// future margin ahead counts as now, one beyond it never does).
    fn fresh(stamp: Option<u64>, now: u64, timeout: u64) -> bool {
        stamp.is_some_and(|s| stamp::check(s, now, timeout).is_fresh())
    }

    /// A body mocap sample: fuses it and returns the state at its stamp.
    /// `now_ns` is the service clock at reception, for staleness. A sample
    /// stamped in the future is dropped; the state is then the prediction
    /// at the last good body stamp, flagged [`InvalidReasons::FUTURE_STAMP`].
    pub fn on_body(&mut self, m: &MocapPose, now_ns: u64) -> UamState {
        self.body_rx_ns = Some(now_ns);
        (self.body_bad, self.body_outlier, self.body_future) = Self::mocap(
            &mut self.body,
            &mut self.body_last_ns,
            &mut self.body_rp,
            m,
            now_ns,
            &mut self.counters,
        );
        let t = if self.body_future {
            self.body_last_ns.unwrap_or(now_ns)
        } else {
            m.header.stamp_ns.max(self.body_last_ns.unwrap_or(0))
        };
        self.state_at(t, now_ns)
    }

    /// True while the joint state reports the gripper closed: from the
    /// grasp on, the target is in the gripper.
    pub fn holding_target(&self) -> bool {
        self.joints.msg.is_some_and(|j| j.gripper_closed != 0)
    }

    /// The service's health at `now_ns`: `Error` while no body mocap
    /// message arrived within the mocap timeout (none at all, or the source
    /// went silent), `Degraded` while the last state was invalid or
    /// followed a dropped future-stamped input, `Ok` otherwise (naming any
    /// non-fatal reason in the detail).
    pub fn health(&self, now_ns: u64) -> (ServiceState, String) {
        let mut detail = String::new();
        let state = self.health_into(now_ns, &mut detail);
        (state, detail)
    }

    /// [`Estimator::health`], the detail written into `detail` (cleared
    /// first): the loop's form, which reuses the buffer and does not
    /// allocate once it has held the detail.
    pub fn health_into(&self, now_ns: u64, detail: &mut String) -> ServiceState {
        use std::fmt::Write;
        detail.clear();
        if !Self::fresh(self.body_rx_ns, now_ns, self.params.mocap_timeout_ns) {
            detail.push_str("no mocap");
            return ServiceState::Error;
        }
        match self.last_reasons {
            None => ServiceState::Ok,
            Some(r) if r.is_empty() => ServiceState::Ok,
            Some(r) if r.intersects(self.fatal()) => {
                let _ = write!(detail, "invalid: {r}");
                ServiceState::Degraded
            }
            // A dropped future stamp is a faulty input; other non-fatal
            // reasons (mocap attitude, a rejected outlier, a held target)
            // keep the service Ok and are named in the detail.
            Some(r) if r.contains(InvalidReasons::FUTURE_STAMP) => {
                let _ = write!(detail, "degraded: {r}");
                ServiceState::Degraded
            }
            Some(r) => {
                let _ = write!(detail, "degraded: {r}");
                ServiceState::Ok
            }
        }
    }

    /// The reasons that make a state invalid now: all of
    /// [`InvalidReasons::FATAL`], except target staleness while the target is held.
    fn fatal(&self) -> InvalidReasons {
        if self.holding_target() {
            InvalidReasons::FATAL - InvalidReasons::TARGET_STALE
        } else {
            InvalidReasons::FATAL
        }
    }

    /// The fused state at sample time `t_ns`, judged for staleness at `now_ns`.
    pub fn state_at(&mut self, t_ns: u64, now_ns: u64) -> UamState {
        let p = &self.params;
        let mut reasons = InvalidReasons::empty();
        let mut s = UamState::default();
        s.header.stamp_ns = t_ns;

        if !Self::fresh(self.body.last_accepted_ns(), now_ns, p.mocap_timeout_ns) {
            reasons |= InvalidReasons::BODY_STALE;
        }
        if !Self::fresh(self.target.last_accepted_ns(), now_ns, p.mocap_timeout_ns) {
            reasons |= InvalidReasons::TARGET_STALE;
        }
        if self.body_bad || self.target_bad || self.joints.non_finite {
            reasons |= InvalidReasons::NON_FINITE;
        }
        if self.body_outlier {
            reasons |= InvalidReasons::BODY_OUTLIER;
        }
        if self.target_outlier {
            reasons |= InvalidReasons::TARGET_OUTLIER;
        }
        if self.body_future || self.target_future || self.joints.future || self.autopilot.future {
            reasons |= InvalidReasons::FUTURE_STAMP;
        }

        // Attitude: roll and pitch from the autopilot while fresh, else mocap.
        let ap = self.autopilot.msg.filter(|a| {
            a.attitude_valid != 0
                && Self::fresh(Some(a.header.stamp_ns), now_ns, p.autopilot_timeout_ns)
        });
        if ap.is_none() {
            reasons |= InvalidReasons::AUTOPILOT_STALE;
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
                    reasons |= InvalidReasons::JOINT_COUNT;
                }
            }
            _ => reasons |= InvalidReasons::JOINTS_STALE,
        }
        // A joint whose servo has not answered in the driver's last few
        // cycles is not measured, however fresh the joint state's stamp
        // (the driver's own silence is the timeout above).
        if let Some(j) = &self.joints.msg {
            let latest = j.header.stamp_ns;
            if self.joint_live_ns[..n]
                .iter()
                .any(|t| t.is_none_or(|t| latest.saturating_sub(t) > p.servo_live_budget_ns))
            {
                reasons |= InvalidReasons::JOINTS_STALE;
            }
        }
        if let Some(j) = &self.joints.msg {
            let m = (j.count as usize).min(n);
            s.joint_count = n as u64;
            s.q_rad[..m].copy_from_slice(&j.q_rad[..m]);
            s.qdot_radps[..m].copy_from_slice(&j.qdot_radps[..m]);
            s.gripper_closed = j.gripper_closed;
            // Only a measured hold: the arm driver sets it only from the
            // gripper servo's answers.
            s.gripper_holding = u64::from(j.gripper_holding != 0 && j.gripper_ok != 0);
            s.gripper_configured = j.gripper_configured;
        }
        let ee_known = self.body.initialised() && self.joints.msg.is_some();
        if ee_known {
            let body = BodyPose {
                position: s.body_position_w_m,
                rpy: s.body_rpy_rad,
            };
            match ee_pose_world(&self.model, &body, &s.q_rad[..n]) {
                Ok(x) => {
                    s.ee_position_w_m = [x[0], x[1], x[2]];
                    s.ee_rpy_rad = [x[3], x[4], x[5]];
                }
                Err(_) => reasons |= InvalidReasons::NON_FINITE,
            }
        }

        // From the grasp on, a lost target marker is expected: the object is
        // in the gripper and follows the EE at its last offset, moving with
        // the body (the arm's own motion is not added).
        if !reasons.contains(InvalidReasons::TARGET_STALE) {
            self.target_from_ee = ee_known
                .then(|| [0, 1, 2].map(|i| s.target_position_w_m[i] - s.ee_position_w_m[i]));
        } else if self.holding_target() && ee_known {
            let o = self.target_from_ee.unwrap_or([0.0; 3]);
            s.target_position_w_m = [0, 1, 2].map(|i| s.ee_position_w_m[i] + o[i]);
            s.target_velocity_w_mps = s.body_velocity_w_mps;
            s.target_yaw_rate_radps = s.body_yaw_rate_radps;
        }

        s.outliers_rejected = self.counters.outliers;
        s.invalid_reasons = reasons.bits();
        s.valid = u64::from(!reasons.intersects(self.fatal()));
        self.last_reasons = Some(reasons);
        self.counters.states += 1;
        if s.valid == 0 {
            self.counters.invalid_states += 1;
        }
        s
    }
}

/// The names of the reason bits set in `bits`, comma-separated.
pub fn reasons_text(bits: u64) -> String {
    InvalidReasons::from_bits_retain(bits).to_string()
}
