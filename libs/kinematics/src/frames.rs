//! Conversions between the stack's frames (world ENU, body FLU) and the
//! autopilot's frames (world NED, body FRD), and angle wrapping.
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
