//! Constant-velocity Kalman filters: one per axis, and a rigid-body track
//! (x, y, z and yaw) with an outlier gate.

use uam_kinematics::frames::wrap_angle;

/// A constant-velocity Kalman filter on one axis: state `(p, v)`, white
/// acceleration noise of density `accel_noise` (m/s² or rad/s²), measurement
/// noise `meas_noise` (1 σ) on `p`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CvFilter {
    /// Position estimate.
    pub p: f64,
    /// Velocity estimate.
    pub v: f64,
    /// Covariance `[[P00, P01], [P01, P11]]` as `(P00, P01, P11)`.
    pub cov: (f64, f64, f64),
}

impl CvFilter {
    /// A filter at `p` with unknown velocity (0 with a 1 (m/s)² variance).
    pub fn new(p: f64, meas_noise: f64) -> Self {
        CvFilter {
            p,
            v: 0.0,
            cov: (meas_noise * meas_noise, 0.0, 1.0),
        }
    }

    /// Propagates the state by `dt` seconds (`dt ≤ 0` does nothing).
    pub fn predict(&mut self, dt: f64, accel_noise: f64) {
        if dt.is_nan() || dt <= 0.0 {
            return;
        }
        let (p00, p01, p11) = self.cov;
        let q = accel_noise * accel_noise;
        let (dt2, dt3, dt4) = (dt * dt, dt * dt * dt, dt * dt * dt * dt);
        self.p += self.v * dt;
        self.cov = (
            p00 + 2.0 * dt * p01 + dt2 * p11 + q * dt4 / 4.0,
            p01 + dt * p11 + q * dt3 / 2.0,
            p11 + q * dt2,
        );
    }

    /// Updates with the innovation `y = z − p` (the caller wraps it for angles).
    pub fn update_innovation(&mut self, y: f64, meas_noise: f64) {
        let (p00, p01, p11) = self.cov;
        let s = p00 + meas_noise * meas_noise;
        if s.is_nan() || s <= 0.0 {
            return;
        }
        let (k0, k1) = (p00 / s, p01 / s);
        self.p += k0 * y;
        self.v += k1 * y;
        self.cov = ((1.0 - k0) * p00, (1.0 - k0) * p01, p11 - k1 * p01);
    }

    /// Updates with a position measurement `z`.
    pub fn update(&mut self, z: f64, meas_noise: f64) {
        self.update_innovation(z - self.p, meas_noise);
    }
}

/// Noise and gate of a [`Track`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackParams {
    /// Position measurement noise (1 σ), m.
    pub noise_m: f64,
    /// Yaw measurement noise (1 σ), rad.
    pub yaw_noise_rad: f64,
    /// Acceleration noise density, m/s².
    pub accel_noise_mps2: f64,
    /// Yaw acceleration noise density, rad/s².
    pub yaw_accel_noise_radps2: f64,
    /// A position farther than this from the prediction is an outlier, m.
    pub gate_m: f64,
    /// Consecutive outliers after which the track restarts on the measurement.
    pub reset_after_outliers: u32,
    /// A gap between accepted samples longer than this restarts the track, s.
    pub max_gap_s: f64,
}

/// What a [`Track`] did with a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Update {
    /// Fused.
    Accepted,
    /// Started (first sample, after a long gap, or after too many outliers).
    Reset,
    /// Beyond the gate: rejected, the track only predicted.
    Outlier,
}

/// A rigid body tracked by mocap: position and yaw, each with a
/// constant-velocity filter. Yaw is kept unwrapped inside the filter and
/// updated with the wrapped innovation, so a crossing of ±π is seamless.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    params: TrackParams,
    axes: Option<([CvFilter; 3], CvFilter)>,
    stamp_ns: u64,
    last_accepted_ns: Option<u64>,
    consecutive_outliers: u32,
    /// Outliers rejected so far.
    pub outliers: u64,
    /// Restarts so far (not counting the first sample).
    pub resets: u64,
}

impl Track {
    /// An empty track.
    pub fn new(params: TrackParams) -> Self {
        Track {
            params,
            axes: None,
            stamp_ns: 0,
            last_accepted_ns: None,
            consecutive_outliers: 0,
            outliers: 0,
            resets: 0,
        }
    }

    /// True once a sample was fused.
    pub fn initialised(&self) -> bool {
        self.axes.is_some()
    }

    /// Time of the last accepted measurement, ns.
    pub fn last_accepted_ns(&self) -> Option<u64> {
        self.last_accepted_ns
    }

    fn reset_to(&mut self, t_ns: u64, pos: [f64; 3], yaw: f64) {
        let p = &self.params;
        let axes = pos.map(|x| CvFilter::new(x, p.noise_m));
        self.axes = Some((axes, CvFilter::new(yaw, p.yaw_noise_rad)));
        self.stamp_ns = t_ns;
        self.last_accepted_ns = Some(t_ns);
        self.consecutive_outliers = 0;
    }

    /// Propagates the filter to `t_ns` (never backwards).
    pub fn predict_to(&mut self, t_ns: u64) {
        if t_ns <= self.stamp_ns {
            return;
        }
        let dt = (t_ns - self.stamp_ns) as f64 * 1e-9;
        let p = self.params;
        if let Some((axes, yaw)) = &mut self.axes {
            for a in axes.iter_mut() {
                a.predict(dt, p.accel_noise_mps2);
            }
            yaw.predict(dt, p.yaw_accel_noise_radps2);
        }
        self.stamp_ns = t_ns;
    }

    /// Fuses a finite measurement taken at `t_ns`. A sample older than the
    /// track's time is fused at the track's time (the caller drops
    /// out-of-order samples before).
    pub fn update(&mut self, t_ns: u64, pos: [f64; 3], yaw: f64) -> Update {
        let gap_ok = self
            .last_accepted_ns
            .is_some_and(|l| (t_ns.saturating_sub(l) as f64) * 1e-9 <= self.params.max_gap_s);
        if self.axes.is_none() || !gap_ok {
            if self.axes.is_some() {
                self.resets += 1;
            }
            self.reset_to(t_ns, pos, yaw);
            return Update::Reset;
        }
        self.predict_to(t_ns);
        let p = self.params;
        let Some((axes, yaw_f)) = &mut self.axes else {
            return Update::Reset;
        };
        let d2: f64 = axes
            .iter()
            .zip(pos)
            .map(|(a, z)| (z - a.p) * (z - a.p))
            .sum();
        if d2.sqrt() > p.gate_m {
            self.outliers += 1;
            self.consecutive_outliers += 1;
            if self.consecutive_outliers >= p.reset_after_outliers.max(1) {
                self.resets += 1;
                self.reset_to(t_ns, pos, yaw);
                return Update::Reset;
            }
            return Update::Outlier;
        }
        for (a, z) in axes.iter_mut().zip(pos) {
            a.update(z, p.noise_m);
        }
        yaw_f.update_innovation(wrap_angle(yaw - yaw_f.p), p.yaw_noise_rad);
        // Keep the unwrapped yaw near the principal range without changing the filter.
        if yaw_f.p.abs() > 4.0 * std::f64::consts::PI {
            yaw_f.p = wrap_angle(yaw_f.p);
        }
        self.consecutive_outliers = 0;
        self.last_accepted_ns = Some(t_ns);
        Update::Accepted
    }

    /// Position, velocity, yaw (wrapped to (−π, π]) and yaw rate at the
    /// track's time; `None` before the first sample.
    pub fn estimate(&self) -> Option<TrackEstimate> {
        let (axes, yaw) = self.axes.as_ref()?;
        Some(TrackEstimate {
            position: axes.map(|a| a.p),
            velocity: axes.map(|a| a.v),
            yaw: wrap_angle(yaw.p),
            yaw_rate: yaw.v,
        })
    }

    /// The estimate predicted to `t_ns` without changing the track.
    pub fn estimate_at(&self, t_ns: u64) -> Option<TrackEstimate> {
        let mut t = self.clone();
        t.predict_to(t_ns);
        t.estimate()
    }
}

/// The state of a [`Track`] at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackEstimate {
    /// Position (ENU), m.
    pub position: [f64; 3],
    /// Velocity (ENU), m/s.
    pub velocity: [f64; 3],
    /// Yaw, rad, in (−π, π].
    pub yaw: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
}
