//! Conversions between the stack's frames (world ENU, body FLU), the
//! autopilot's frames (world NED, body FRD) and motion-capture worlds, and
//! angle wrapping.
//!
//! - ENU ↔ NED: `(x, y, z) ↦ (y, x, −z)` (the same map both ways).
//! - FLU ↔ FRD: `(x, y, z) ↦ (x, −y, −z)` (the same map both ways).
//! - Attitudes: `R_ned_frd = M R_enu_flu B` with `M` the ENU↔NED and `B` the
//!   FLU↔FRD matrix. For RPY this gives roll unchanged, pitch negated and
//!   `ψ_ned = π/2 − ψ_enu` (wrapped).
//! - Quaternions are `[w, x, y, z]` (scalar first, as MAVLink sends them) and
//!   rotate body vectors into the world frame.
//! - Body angular rates convert like body vectors ([`flu_to_frd`]), world
//!   velocities like world vectors ([`enu_to_ned`]).
//! - Motion capture ([`MocapWorld`]): a Z-up mocap world is ENU as is, a
//!   Y-up one (Motive's default) maps by `C = Rx(+90°)`; then the world
//!   offset and yaw. Mocap quaternions are `[x, y, z, w]` (scalar last, as
//!   VRPN and NatNet send them).

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion};

use crate::rotation::{matrix_to_rpy, rpy_to_matrix};

/// Wraps an angle to `(−π, π]`. Non-finite input is returned unchanged.
pub fn wrap_angle(a: f64) -> f64 {
    if !a.is_finite() {
        return a;
    }
    let w = a.rem_euclid(2.0 * PI); // [0, 2π)
    if w > PI { w - 2.0 * PI } else { w }
}

/// A world vector from ENU to NED.
pub fn enu_to_ned(v: [f64; 3]) -> [f64; 3] {
    [v[1], v[0], -v[2]]
}

/// A world vector from NED to ENU.
pub fn ned_to_enu(v: [f64; 3]) -> [f64; 3] {
    [v[1], v[0], -v[2]]
}

/// A body vector from FLU (forward, left, up) to FRD (forward, right, down).
pub fn flu_to_frd(v: [f64; 3]) -> [f64; 3] {
    [v[0], -v[1], -v[2]]
}

/// A body vector from FRD to FLU.
pub fn frd_to_flu(v: [f64; 3]) -> [f64; 3] {
    [v[0], -v[1], -v[2]]
}

/// Yaw from ENU (0 = east, counter-clockwise) to NED (0 = north, clockwise): `π/2 − ψ`, wrapped.
pub fn yaw_enu_to_ned(yaw_enu: f64) -> f64 {
    wrap_angle(FRAC_PI_2 - yaw_enu)
}

/// Yaw from NED to ENU: `π/2 − ψ`, wrapped.
pub fn yaw_ned_to_enu(yaw_ned: f64) -> f64 {
    wrap_angle(FRAC_PI_2 - yaw_ned)
}

fn enu_ned_matrix() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

fn flu_frd_matrix() -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)
}

/// Rotation matrix body→world from ENU/FLU to NED/FRD (and back: the map is an involution).
pub fn rotation_enu_flu_to_ned_frd(r: &Matrix3<f64>) -> Matrix3<f64> {
    enu_ned_matrix() * r * flu_frd_matrix()
}

/// Rotation matrix body→world from NED/FRD to ENU/FLU.
pub fn rotation_ned_frd_to_enu_flu(r: &Matrix3<f64>) -> Matrix3<f64> {
    enu_ned_matrix() * r * flu_frd_matrix()
}

/// Attitude RPY (ZYX) of FLU in ENU to RPY of FRD in NED.
///
/// Away from ±90° pitch this is `(φ, −θ, π/2 − ψ)`; it is computed through the
/// rotation matrix so it is also right at the gimbal lock.
pub fn rpy_enu_flu_to_ned_frd(rpy: [f64; 3]) -> [f64; 3] {
    matrix_to_rpy(&rotation_enu_flu_to_ned_frd(&rpy_to_matrix(rpy)))
}

/// Attitude RPY (ZYX) of FRD in NED to RPY of FLU in ENU.
pub fn rpy_ned_frd_to_enu_flu(rpy: [f64; 3]) -> [f64; 3] {
    matrix_to_rpy(&rotation_ned_frd_to_enu_flu(&rpy_to_matrix(rpy)))
}

/// Unit quaternion `[w, x, y, z]` of a rotation matrix (sign chosen with `w ≥ 0`).
pub fn matrix_to_quat(r: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    if w < 0.0 {
        [-w, -x, -y, -z]
    } else {
        [w, x, y, z]
    }
}

/// Rotation matrix of a quaternion `[w, x, y, z]`; it is normalised first.
/// A zero or non-finite quaternion gives the identity.
pub fn quat_to_matrix(q: [f64; 4]) -> Matrix3<f64> {
    let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
    let n = quat.norm();
    if !n.is_finite() || n < 1e-12 {
        return Matrix3::identity();
    }
    UnitQuaternion::from_quaternion(quat)
        .to_rotation_matrix()
        .into_inner()
}

/// Quaternion `[w, x, y, z]` of ZYX roll, pitch, yaw.
pub fn rpy_to_quat(rpy: [f64; 3]) -> [f64; 4] {
    matrix_to_quat(&rpy_to_matrix(rpy))
}

/// ZYX roll, pitch, yaw of a quaternion `[w, x, y, z]`.
pub fn quat_to_rpy(q: [f64; 4]) -> [f64; 3] {
    matrix_to_rpy(&quat_to_matrix(q))
}

/// Attitude quaternion (FLU→ENU) to the autopilot's quaternion (FRD→NED).
pub fn quat_enu_flu_to_ned_frd(q: [f64; 4]) -> [f64; 4] {
    matrix_to_quat(&rotation_enu_flu_to_ned_frd(&quat_to_matrix(q)))
}

/// Autopilot quaternion (FRD→NED) to the stack's quaternion (FLU→ENU).
pub fn quat_ned_frd_to_enu_flu(q: [f64; 4]) -> [f64; 4] {
    matrix_to_quat(&rotation_ned_frd_to_enu_flu(&quat_to_matrix(q)))
}

/// Which axis of a motion-capture system's world frame points up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UpAxis {
    /// Z up (Vicon, Qualisys, Motive set to Z-up): the world is ENU as is.
    #[default]
    Z,
    /// Y up (Motive's default): mapped to Z up by `C = Rx(+90°)`.
    Y,
}

/// How a motion-capture world frame sits in the stack's ENU world.
///
/// A mocap position `p` maps to `Rz(yaw) C p + offset` and a rigid-body
/// orientation `R` to `Rz(yaw) C R Cᵀ`, where `C` is the identity for a
/// Z-up world and `Rx(+90°)` for a Y-up one (DESIGN.md §3): positions
/// `(x, y, z) ↦ (x, −z, y)`, quaternions `(qx, qy, qz, qw) ↦ (qx, −qz, qy, qw)`.
/// So the mocap world's origin is at `offset_m` in ENU and its (Z-up) x axis
/// points `yaw_rad` counter-clockwise from east. The rigid body's +x is the
/// vehicle's forward axis: a body defined level and facing the mocap +x
/// axis is level and facing east (yaw 0) with no world yaw.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MocapWorld {
    /// The mocap world's up axis.
    pub up: UpAxis,
    /// Position of the mocap origin in ENU, m.
    pub offset_m: [f64; 3],
    /// Rotation of the mocap world about ENU z, rad (counter-clockwise).
    pub yaw_rad: f64,
}

/// A position in a Y-up mocap world to the Z-up one: `C = Rx(+90°)`,
/// `(x, y, z) ↦ (x, −z, y)`.
pub fn y_up_to_z_up(p: [f64; 3]) -> [f64; 3] {
    [p[0], -p[2], p[1]]
}

/// A rigid-body quaternion `[x, y, z, w]` in a Y-up mocap world to the Z-up
/// one, by conjugation with `C = Rx(+90°)`: `(qx, qy, qz, qw) ↦ (qx, −qz, qy, qw)`.
pub fn quat_xyzw_y_up_to_z_up(q: [f64; 4]) -> [f64; 4] {
    [q[0], -q[2], q[1], q[3]]
}

/// A position in a Z-up mocap world to a Y-up one, the inverse of
/// [`y_up_to_z_up`]: `Cᵀ = Rx(−90°)`, `(x, y, z) ↦ (x, z, −y)` (how a
/// simulated Motive serves an ENU world).
pub fn z_up_to_y_up(p: [f64; 3]) -> [f64; 3] {
    [p[0], p[2], -p[1]]
}

/// A rigid-body quaternion `[x, y, z, w]` in a Z-up mocap world to a Y-up
/// one, the inverse of [`quat_xyzw_y_up_to_z_up`]: `(qx, qy, qz, qw) ↦ (qx, qz, −qy, qw)`.
pub fn quat_xyzw_z_up_to_y_up(q: [f64; 4]) -> [f64; 4] {
    [q[0], q[2], -q[1], q[3]]
}

impl MocapWorld {
    /// A mocap position (m) in ENU.
    pub fn position_to_enu(&self, p: [f64; 3]) -> [f64; 3] {
        let p = match self.up {
            UpAxis::Z => p,
            UpAxis::Y => y_up_to_z_up(p),
        };
        let (s, c) = self.yaw_rad.sin_cos();
        [
            c * p[0] - s * p[1] + self.offset_m[0],
            s * p[0] + c * p[1] + self.offset_m[1],
            p[2] + self.offset_m[2],
        ]
    }

    /// A mocap rigid-body quaternion `[x, y, z, w]` to the body's
    /// orientation in ENU, `[x, y, z, w]` (not normalised: the norm is kept).
    pub fn quat_xyzw_to_enu(&self, q: [f64; 4]) -> [f64; 4] {
        let [x, y, z, w] = match self.up {
            UpAxis::Z => q,
            UpAxis::Y => quat_xyzw_y_up_to_z_up(q),
        };
        // Rz(yaw) ⊗ q, with Rz(yaw) = (0, 0, sin(yaw/2), cos(yaw/2)).
        let (s, c) = (0.5 * self.yaw_rad).sin_cos();
        [c * x - s * y, c * y + s * x, c * z + s * w, c * w - s * z]
    }

    /// A mocap rigid-body quaternion `[x, y, z, w]` to ZYX roll, pitch, yaw
    /// of the body (FLU) in ENU, rad.
    pub fn rpy_of_quat_xyzw(&self, q: [f64; 4]) -> [f64; 3] {
        let [x, y, z, w] = self.quat_xyzw_to_enu(q);
        quat_to_rpy([w, x, y, z])
    }
}

#[cfg(test)]
mod mocap_tests {
    use super::*;
    use std::f64::consts::FRAC_1_SQRT_2;

    #[test]
    fn z_up_to_y_up_inverts_the_y_up_mapping() {
        // Hand-computed: ENU east-north-up (1, 2, 3) is (1, 3, -2) in a Y-up world.
        close(&z_up_to_y_up([1.0, 2.0, 3.0]), &[1.0, 3.0, -2.0]);
        close(
            &y_up_to_z_up(z_up_to_y_up([1.0, 2.0, 3.0])),
            &[1.0, 2.0, 3.0],
        );
        // A yaw of +90° in ENU (east to north) is +90° about the Y-up
        // world's +y axis (its +x to its −z, which is north).
        let h = FRAC_1_SQRT_2;
        let q = quat_xyzw_z_up_to_y_up([0.0, 0.0, h, h]);
        close(&q, &[0.0, h, 0.0, h]);
        let q = [0.1, -0.2, 0.3, 0.9];
        close(&quat_xyzw_y_up_to_z_up(quat_xyzw_z_up_to_y_up(q)), &q);
        // Served as Motive does, read back through the Y-up mocap world.
        let rpy = [0.1, -0.2, 0.7];
        let [w, x, y, z] = rpy_to_quat(rpy);
        let back = Y_UP.rpy_of_quat_xyzw(quat_xyzw_z_up_to_y_up([x, y, z, w]));
        for (a, b) in back.iter().zip(rpy) {
            assert!((a - b).abs() < 1e-9, "{back:?} != {rpy:?}");
        }
        close(
            &Y_UP.position_to_enu(z_up_to_y_up([1.0, 2.0, 3.0])),
            &[1.0, 2.0, 3.0],
        );
    }

    fn close(a: &[f64], b: &[f64]) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-12, "{a:?} != {b:?}");
        }
    }

    const Y_UP: MocapWorld = MocapWorld {
        up: UpAxis::Y,
        offset_m: [0.0; 3],
        yaw_rad: 0.0,
    };

    #[test]
    fn a_level_body_facing_plus_x_in_a_y_up_world_is_level_facing_east() {
        // Identity orientation, 1.5 m above the floor (y up), 2 m along +x,
        // 0.5 m along +z (which is -y, south, in ENU).
        close(&Y_UP.position_to_enu([2.0, 1.5, 0.5]), &[2.0, -0.5, 1.5]);
        close(
            &Y_UP.rpy_of_quat_xyzw([0.0, 0.0, 0.0, 1.0]),
            &[0.0, 0.0, 0.0],
        );
        // Z up: as is.
        let z = MocapWorld::default();
        close(&z.position_to_enu([2.0, 1.5, 0.5]), &[2.0, 1.5, 0.5]);
    }

    #[test]
    fn a_yaw_about_the_up_axis_is_an_enu_yaw() {
        let h = FRAC_1_SQRT_2;
        // +90° about Y (up): body x goes to mocap -z, which is ENU +y (north).
        let q = [0.0, h, 0.0, h];
        close(&Y_UP.quat_xyzw_to_enu(q), &[0.0, 0.0, h, h]);
        close(&Y_UP.rpy_of_quat_xyzw(q), &[0.0, 0.0, FRAC_PI_2]);
        // The same body in a Z-up world: +90° about z.
        close(
            &MocapWorld::default().rpy_of_quat_xyzw([0.0, 0.0, h, h]),
            &[0.0, 0.0, FRAC_PI_2],
        );
        // Pitch: +90° about Y-up's x is about ENU x (roll), since x stays x.
        let roll = Y_UP.rpy_of_quat_xyzw([(0.25f64).sin(), 0.0, 0.0, (0.25f64).cos()]);
        close(&roll, &[0.5, 0.0, 0.0]);
        // A rotation about Y-up's z (which is ENU -y) of +0.5 rad is a
        // pitch of -0.5 rad in ENU.
        let p = Y_UP.rpy_of_quat_xyzw([0.0, 0.0, (0.25f64).sin(), (0.25f64).cos()]);
        close(&p, &[0.0, -0.5, 0.0]);
    }

    #[test]
    fn the_world_offset_and_yaw_come_after_the_axis_mapping() {
        let w = MocapWorld {
            up: UpAxis::Y,
            offset_m: [10.0, 20.0, 0.5],
            yaw_rad: FRAC_PI_2,
        };
        // (1, 2, 3) Y-up → (1, -3, 2) Z-up → Rz(90°): (3, 1, 2) → + offset.
        close(&w.position_to_enu([1.0, 2.0, 3.0]), &[13.0, 21.0, 2.5]);
        // A body level facing mocap +x faces ENU north (yaw 90°).
        close(
            &w.rpy_of_quat_xyzw([0.0, 0.0, 0.0, 1.0]),
            &[0.0, 0.0, FRAC_PI_2],
        );
        // And one yawed +90° in the mocap world faces west.
        let h = FRAC_1_SQRT_2;
        let rpy = w.rpy_of_quat_xyzw([0.0, h, 0.0, h]);
        close(&[rpy[0], rpy[1], wrap_angle(rpy[2] - PI)], &[0.0, 0.0, 0.0]);
        // The quaternion keeps its norm.
        let q = w.quat_xyzw_to_enu([0.2, 0.4, 0.4, 0.8]);
        let n: f64 = q.iter().map(|x| x * x).sum();
        assert!((n - 1.0).abs() < 1e-12);
    }

    #[test]
    fn orientation_maps_by_conjugation() {
        // R_enu = C R Cᵀ for an arbitrary rotation, against the matrices.
        let q = [0.1, -0.2, 0.3, (1.0f64 - 0.14).sqrt()];
        let c = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0);
        let r = quat_to_matrix([q[3], q[0], q[1], q[2]]);
        let want = c * r * c.transpose();
        let [x, y, z, w] = Y_UP.quat_xyzw_to_enu(q);
        let got = quat_to_matrix([w, x, y, z]);
        close(got.as_slice(), want.as_slice());
    }
}
