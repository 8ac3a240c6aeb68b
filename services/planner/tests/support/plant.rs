//! A kinematic plant for closed-loop runs of the planner: the body and
//! the joints integrate the commanded rates exactly (body += v dt,
//! q += q̇ dt); the target follows the scenario.

#![allow(dead_code)]

use uam_config::{Airframe, FromAirframe, Scenario};
use uam_kinematics::{BodyPose, UamModel, ee_pose_world};
use uam_msgs::UamState;

/// The plant.
pub struct Plant {
    /// The model of the airframe.
    pub model: UamModel,
    /// Body position, m.
    pub body: [f64; 3],
    /// Body yaw, rad.
    pub yaw: f64,
    /// Joint positions, rad.
    pub q: Vec<f64>,
    /// The scenario (target motion).
    pub scenario: Scenario,
}

impl Plant {
    /// The scenario's initial state.
    pub fn new(a: &Airframe, s: &Scenario) -> Self {
        Plant {
            model: UamModel::from_airframe(a),
            body: s.sim.initial.body_position_w_m,
            yaw: s.sim.initial.body_yaw_rad,
            q: s.sim.initial.q_rad.clone(),
            scenario: s.clone(),
        }
    }

    /// The target's position and velocity at `t` s (at rest, then a ramp to
    /// the platform velocity).
    pub fn target(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let tg = &self.scenario.sim.target;
        let tau = (t - tg.start_s).max(0.0);
        let ramp = tg.ramp_s.max(1e-9);
        let (dist, frac) = if tau < ramp {
            (0.5 * tau * tau / ramp, tau / ramp)
        } else {
            (tau - 0.5 * ramp, 1.0)
        };
        let p = [0, 1, 2].map(|i| tg.position_w_m[i] + tg.velocity_w_mps[i] * dist);
        let v = tg.velocity_w_mps.map(|v| v * frac);
        (p, v)
    }

    /// The state an ideal estimator would publish at `t_ns`.
    pub fn state(&self, t_ns: u64) -> UamState {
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
        let x = ee_pose_world(&self.model, &BodyPose::level(self.body, self.yaw), &self.q).unwrap();
        s.ee_position_w_m = [x[0], x[1], x[2]];
        s.ee_rpy_rad = [x[3], x[4], x[5]];
        let (p, v) = self.target(t);
        s.target_position_w_m = p;
        s.target_velocity_w_mps = v;
        s
    }

    /// Integrates ξ = [Ṗ_b, ψ̇_b, q̇] over `dt`.
    pub fn apply(&mut self, xi: &[f64], dt: f64) {
        for (b, v) in self.body.iter_mut().zip(xi) {
            *b += v * dt;
        }
        self.yaw += xi[3] * dt;
        for (q, qd) in self.q.iter_mut().zip(&xi[4..]) {
            *q += qd * dt;
        }
    }
}
