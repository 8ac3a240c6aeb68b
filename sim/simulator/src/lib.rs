//! Loopback simulator of the UAM flight stack (SITL).
//!
//! The plant: the quadrotor's translational velocity loop (first order to
//! the autopilot's velocity setpoint, with the roll and pitch the
//! acceleration implies) and yaw; the arm joints, driven by emulated servos
//! that answer the arm driver on a pseudo-terminal; the target on its moving
//! platform; the gripper (a grasp succeeds when it closes while the EE is
//! within tolerance of the target, and the object then moves with the EE).
//! The binary serves an emulated PX4-like autopilot over UDP MAVLink and
//! publishes emulated motion capture, the sim clock and the ground truth.
//!
//! | topic | direction | type | rate |
//! |---|---|---|---|
//! | `mocap/body`, `mocap/target` | out | `MocapPose` | 120 Hz sim time |
//! | `sim/clock` | out | `SimClock` | 1 kHz sim time (no wake-ups: readers poll) |
//! | `sim/truth` | out | `SimTruth` | with each mocap frame |
//! | `arm/joint_state` | in | `JointState` | the gripper command as the arm driver applied it |
//! | `health/simulator` | out | `Health` | 10 Hz |
//!
//! The scenario's `[pilot]` plays the RC switches on the emulated autopilot
//! ([`pilot::PilotScript`]): arm, OFFBOARD, an optional takeover to POSCTL.
//!
//! Everything here is a plain struct stepped by the binary's loop: no IPC.

pub mod pilot;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::collections::VecDeque;
use uam_config::{Airframe, FromAirframe, Scenario};
use uam_kinematics::{BodyPose, UamModel, cog_task, ee_pose_world};

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;

/// What the autopilot asks of the vehicle, ENU.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VelocityCommand {
    /// Velocity (ENU), m/s.
    pub velocity_w_mps: [f64; 3],
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
}

/// The quadrotor: a first-order velocity loop and a first-order yaw-rate loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Quadrotor {
    /// Position (ENU), m.
    pub position_w_m: [f64; 3],
    /// Velocity (ENU), m/s.
    pub velocity_w_mps: [f64; 3],
    /// Acceleration (ENU) of the last step, m/s².
    pub accel_w_mps2: [f64; 3],
    /// Yaw, rad.
    pub yaw_rad: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    tau_v: f64,
    tau_yaw: f64,
}

impl Quadrotor {
    /// A hovering quadrotor.
    pub fn new(position_w_m: [f64; 3], yaw_rad: f64, tau_v: f64, tau_yaw: f64) -> Self {
        Quadrotor {
            position_w_m,
            velocity_w_mps: [0.0; 3],
            accel_w_mps2: [0.0; 3],
            yaw_rad,
            yaw_rate_radps: 0.0,
            tau_v,
            tau_yaw,
        }
    }

    /// Advances by `dt` toward `cmd` (exact discretisation of the first-order loops).
    pub fn step(&mut self, dt: f64, cmd: &VelocityCommand) {
        let a = 1.0 - (-dt / self.tau_v).exp();
        for i in 0..3 {
            let v0 = self.velocity_w_mps[i];
            let v1 = v0 + a * (cmd.velocity_w_mps[i] - v0);
            self.accel_w_mps2[i] = (v1 - v0) / dt;
            self.position_w_m[i] += 0.5 * (v0 + v1) * dt;
            self.velocity_w_mps[i] = v1;
        }
        let ay = 1.0 - (-dt / self.tau_yaw).exp();
        let r0 = self.yaw_rate_radps;
        self.yaw_rate_radps = r0 + ay * (cmd.yaw_rate_radps - r0);
        self.yaw_rad = uam_kinematics::frames::wrap_angle(
            self.yaw_rad + 0.5 * (r0 + self.yaw_rate_radps) * dt,
        );
    }

    /// Roll, pitch, yaw: the tilt that produces the horizontal acceleration
    /// (FLU: forward acceleration pitches the nose down, θ > 0; leftward
    /// acceleration rolls right, φ < 0).
    pub fn rpy_rad(&self) -> [f64; 3] {
        let (s, c) = self.yaw_rad.sin_cos();
        let [ax, ay, _] = self.accel_w_mps2;
        let fwd = c * ax + s * ay;
        let left = -s * ax + c * ay;
        [-(left / G).atan(), (fwd / G).atan(), self.yaw_rad]
    }

    /// The body pose.
    pub fn pose(&self) -> BodyPose {
        BodyPose {
            position: self.position_w_m,
            rpy: self.rpy_rad(),
        }
    }
}

/// The target's platform: at rest until `start_s`, then ramping up to its
/// velocity over `ramp_s`, stopping after `move_duration_s` (0: never).
#[derive(Debug, Clone, PartialEq)]
pub struct Platform {
    start: [f64; 3],
    velocity: [f64; 3],
    start_s: f64,
    ramp_s: f64,
    duration_s: f64,
}

impl Platform {
    /// The platform of a scenario.
    pub fn new(s: &Scenario) -> Self {
        Platform {
            start: s.target.position_w_m,
            velocity: s.target.velocity_w_mps,
            start_s: s.target.start_s,
            ramp_s: s.target.ramp_s,
            duration_s: s.target.move_duration_s,
        }
    }

    /// Distance travelled along the velocity direction in units of the velocity, s.
    fn travel(&self, t: f64) -> (f64, f64) {
        let mut tau = (t - self.start_s).max(0.0);
        if self.duration_s > 0.0 {
            tau = tau.min(self.duration_s);
        }
        let moving =
            t > self.start_s && (self.duration_s <= 0.0 || t < self.start_s + self.duration_s);
        let r = self.ramp_s;
        let (s, gain) = if r <= 0.0 {
            (tau, 1.0)
        } else if tau < r {
            (tau * tau / (2.0 * r), tau / r)
        } else {
            (tau - r / 2.0, 1.0)
        };
        (s, if moving { gain } else { 0.0 })
    }

    /// Position (ENU) at sim time `t`, m.
    pub fn position(&self, t: f64) -> [f64; 3] {
        let (s, _) = self.travel(t);
        [0, 1, 2].map(|i| self.start[i] + self.velocity[i] * s)
    }

    /// Velocity (ENU) at sim time `t`, m/s.
    pub fn velocity(&self, t: f64) -> [f64; 3] {
        let (_, g) = self.travel(t);
        self.velocity.map(|v| v * g)
    }
}

/// The gripper and the object.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Gripper {
    /// Sim time the close command arrived, s.
    pub closing_since_s: Option<f64>,
    /// Set once the jaws have closed: (sim time, EE-to-object distance, grasped).
    pub closed: Option<(f64, f64, bool)>,
    /// Object position relative to the EE once grasped (ENU), m.
    pub hold_offset_m: Option<[f64; 3]>,
}

/// The whole plant.
pub struct Plant {
    /// The quadrotor.
    pub body: Quadrotor,
    /// The arm model.
    pub model: UamModel,
    /// The platform.
    pub platform: Platform,
    /// The gripper.
    pub gripper: Gripper,
    /// Sim time, s.
    pub t_s: f64,
    close_s: f64,
    tolerance_m: f64,
    object_yaw: f64,
}

impl Plant {
    /// The plant at the scenario's initial state.
    pub fn new(airframe: &Airframe, scenario: &Scenario) -> Self {
        let p = &scenario.plant;
        Plant {
            body: Quadrotor::new(
                scenario.initial.body_position_w_m,
                scenario.initial.body_yaw_rad,
                p.velocity_tau_s,
                p.yaw_tau_s,
            ),
            model: UamModel::from_airframe(airframe),
            platform: Platform::new(scenario),
            gripper: Gripper::default(),
            t_s: 0.0,
            close_s: scenario.phases.gripper_close_s,
            tolerance_m: scenario.phases.grasp_tolerance_m,
            object_yaw: scenario.target.yaw_rad,
        }
    }

    /// True EE position (ENU) for joint angles `q`, m.
    pub fn ee_position(&self, q: &[f64]) -> [f64; 3] {
        match ee_pose_world(&self.model, &self.body.pose(), q) {
            Ok(p) => [p[0], p[1], p[2]],
            Err(_) => [f64::NAN; 3],
        }
    }

    /// The object's position (ENU): on the platform, or held by the gripper.
    pub fn object_position(&self, q: &[f64]) -> [f64; 3] {
        match self.gripper.hold_offset_m {
            Some(off) => {
                let e = self.ee_position(q);
                [e[0] + off[0], e[1] + off[1], e[2] + off[2]]
            }
            None => self.platform.position(self.t_s),
        }
    }

    /// The object's velocity (ENU) while on the platform (held: the body's), m/s.
    pub fn object_velocity(&self) -> [f64; 3] {
        match self.gripper.hold_offset_m {
            Some(_) => self.body.velocity_w_mps,
            None => self.platform.velocity(self.t_s),
        }
    }

    /// The object's yaw, rad.
    pub fn object_yaw(&self) -> f64 {
        self.object_yaw
    }

    /// True horizontal offset of the arm's CoG from the body's vertical, m.
    pub fn cog_shift(&self, q: &[f64]) -> f64 {
        cog_task(&self.model, &self.body.pose(), q).map_or(f64::NAN, |c| c.horizontal_offset_m())
    }

    /// Advances by `dt`: the body toward `cmd`; the gripper with `close`
    /// (as the arm driver applied it) at joint angles `q`.
    pub fn step(&mut self, dt: f64, cmd: &VelocityCommand, q: &[f64], close: bool) {
        self.body.step(dt, cmd);
        self.t_s += dt;
        let g = &mut self.gripper;
        match (close, g.closing_since_s) {
            (true, None) if g.closed.is_none() => g.closing_since_s = Some(self.t_s),
            (false, _) if g.closed.is_none() => g.closing_since_s = None,
            _ => {}
        }
        if let (Some(since), None) = (self.gripper.closing_since_s, self.gripper.closed)
            && self.t_s - since >= self.close_s
        {
            let e = self.ee_position(q);
            let o = self.platform.position(self.t_s);
            let d = dist(&e, &o);
            let ok = d <= self.tolerance_m;
            self.gripper.closed = Some((self.t_s, d, ok));
            if ok {
                self.gripper.hold_offset_m = Some([o[0] - e[0], o[1] - e[1], o[2] - e[2]]);
            }
        }
    }
}

/// Euclidean distance.
pub fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// A mocap sample before noise: the time it was taken and the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapSample {
    /// Capture time, sim ns.
    pub stamp_ns: u64,
    /// Position (ENU), m.
    pub position_w_m: [f64; 3],
    /// ZYX Euler, rad.
    pub rpy_rad: [f64; 3],
}

/// Emulated motion capture: Gaussian noise, a fixed latency and random dropouts.
pub struct Mocap {
    rng: StdRng,
    noise_m: f64,
    noise_rad: f64,
    latency_ns: u64,
    dropout: f64,
    queue: VecDeque<(MocapSample, MocapSample)>,
}

impl Mocap {
    /// Mocap as the scenario says.
    pub fn new(s: &Scenario) -> Self {
        Mocap {
            rng: StdRng::seed_from_u64(s.mocap.seed),
            noise_m: s.mocap.noise_m,
            noise_rad: s.mocap.noise_rad,
            latency_ns: (s.mocap.latency_ms * 1e6) as u64,
            dropout: s.mocap.dropout_probability,
            queue: VecDeque::new(),
        }
    }

    fn gauss(&mut self) -> f64 {
        // Box–Muller.
        let u1: f64 = self.rng.random::<f64>().max(1e-300);
        let u2: f64 = self.rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    fn noisy(&mut self, s: MocapSample) -> MocapSample {
        let mut o = s;
        for i in 0..3 {
            o.position_w_m[i] += self.noise_m * self.gauss();
            o.rpy_rad[i] += self.noise_rad * self.gauss();
        }
        o
    }

    /// Captures the body and target; returns the frames due for publication
    /// at `now_ns` (after the latency), dropped frames left out.
    pub fn capture(
        &mut self,
        body: MocapSample,
        target: MocapSample,
        now_ns: u64,
    ) -> Vec<(MocapSample, MocapSample)> {
        if self.dropout <= 0.0 || self.rng.random::<f64>() >= self.dropout {
            let (b, t) = (self.noisy(body), self.noisy(target));
            self.queue.push_back((b, t));
        }
        let mut due = Vec::new();
        while let Some((b, _)) = self.queue.front() {
            if b.stamp_ns + self.latency_ns > now_ns {
                break;
            }
            if let Some(f) = self.queue.pop_front() {
                due.push(f);
            }
        }
        due
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> (Airframe, Scenario) {
        let a = Airframe::paper();
        let s = Scenario::paper(Some(&a)).unwrap();
        (a, s)
    }

    #[test]
    fn velocity_loop_is_first_order_and_tilts_with_acceleration() {
        let mut q = Quadrotor::new([0.0; 3], 0.0, 0.15, 0.1);
        let cmd = VelocityCommand {
            velocity_w_mps: [0.5, 0.0, 0.0],
            yaw_rate_radps: 0.0,
        };
        q.step(0.001, &cmd);
        let rpy = q.rpy_rad();
        assert!(
            rpy[1] > 0.0,
            "forward acceleration pitches the nose down: {rpy:?}"
        );
        for _ in 0..149 {
            q.step(0.001, &cmd);
        }
        // After one time constant: 63 % of the step.
        assert!((q.velocity_w_mps[0] - 0.5 * (1.0 - (-1.0f64).exp())).abs() < 1e-6);
        let mut q = Quadrotor::new([0.0; 3], 0.0, 0.15, 0.1);
        q.step(
            0.001,
            &VelocityCommand {
                velocity_w_mps: [0.0, 0.5, 0.0],
                yaw_rate_radps: 0.0,
            },
        );
        assert!(q.rpy_rad()[0] < 0.0, "leftward acceleration rolls right");
        // Yaw 90°: world +y is forward.
        let mut q = Quadrotor::new([0.0; 3], std::f64::consts::FRAC_PI_2, 0.15, 0.1);
        q.step(
            0.001,
            &VelocityCommand {
                velocity_w_mps: [0.0, 0.5, 0.0],
                yaw_rate_radps: 0.0,
            },
        );
        let rpy = q.rpy_rad();
        assert!(rpy[1] > 0.0 && rpy[0].abs() < 1e-9, "{rpy:?}");
    }

    #[test]
    fn platform_waits_ramps_and_moves() {
        let (_, s) = paper();
        let p = Platform::new(&s);
        assert_eq!(p.position(5.0), s.target.position_w_m);
        assert_eq!(p.velocity(9.99), [0.0; 3]);
        let v = s.target.velocity_w_mps[0];
        assert!((p.velocity(s.target.start_s + s.target.ramp_s / 2.0)[0] - v / 2.0).abs() < 1e-12);
        let t = s.target.start_s + 5.0;
        let expect = s.target.position_w_m[0] + v * (5.0 - s.target.ramp_s / 2.0);
        assert!((p.position(t)[0] - expect).abs() < 1e-12);
        // Position is the integral of velocity.
        let (mut x, dt) = (p.position(9.0)[0], 1e-4);
        let mut t = 9.0;
        while t < 13.0 {
            x += p.velocity(t + dt / 2.0)[0] * dt;
            t += dt;
        }
        assert!((x - p.position(t)[0]).abs() < 1e-6);
    }

    #[test]
    fn grasp_succeeds_only_within_tolerance_and_object_follows() {
        let (a, mut s) = paper();
        let q = [0.0, 0.3, 0.2, 0.1];
        s.target.velocity_w_mps = [0.0; 3];
        let mut plant = Plant::new(&a, &s);
        // Put the object at the EE: a grasp.
        plant.platform.start = plant.ee_position(&q);
        let cmd = VelocityCommand::default();
        for _ in 0..300 {
            plant.step(0.001, &cmd, &q, true);
        }
        let (_, d, ok) = plant.gripper.closed.expect("closed after gripper_close_s");
        assert!(ok && d < 1e-9, "{d}");
        let up = VelocityCommand {
            velocity_w_mps: [0.0, 0.0, 0.2],
            yaw_rate_radps: 0.0,
        };
        for _ in 0..1000 {
            plant.step(0.001, &up, &q, true);
        }
        let (o, e) = (plant.object_position(&q), plant.ee_position(&q));
        assert!(dist(&o, &e) < 1e-9, "the object moves with the EE");
        // 5 cm away: the jaws close on nothing.
        let mut plant = Plant::new(&a, &s);
        let e = plant.ee_position(&q);
        plant.platform.start = [e[0] + 0.05, e[1], e[2]];
        for _ in 0..300 {
            plant.step(0.001, &cmd, &q, true);
        }
        let (_, d, ok) = plant.gripper.closed.unwrap();
        assert!(!ok && (d - 0.05).abs() < 1e-6);
        assert!(plant.gripper.hold_offset_m.is_none());
    }

    #[test]
    fn mocap_latency_delays_and_dropouts_drop() {
        let (_, mut s) = paper();
        s.mocap.latency_ms = 20.0;
        s.mocap.noise_m = 0.0;
        s.mocap.noise_rad = 0.0;
        let mut m = Mocap::new(&s);
        let at = |ns| MocapSample {
            stamp_ns: ns,
            position_w_m: [ns as f64, 0.0, 0.0],
            rpy_rad: [0.0; 3],
        };
        assert!(m.capture(at(0), at(0), 0).is_empty());
        assert!(
            m.capture(at(10_000_000), at(10_000_000), 10_000_000)
                .is_empty()
        );
        let due = m.capture(at(20_000_000), at(20_000_000), 20_000_000);
        assert_eq!(due.len(), 1);
        assert_eq!(due[0].0.stamp_ns, 0);
        s.mocap.latency_ms = 0.0;
        s.mocap.dropout_probability = 0.5;
        let mut m = Mocap::new(&s);
        let kept: usize = (0..2000u64).map(|i| m.capture(at(i), at(i), i).len()).sum();
        assert!((800..1200).contains(&kept), "{kept}");
    }
}
