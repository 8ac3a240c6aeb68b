//! Rotations, ZYX (roll–pitch–yaw) Euler angles and the Euler-rate map `T(Θ)`.
//!
//! Convention: `R = Rz(ψ) Ry(θ) Rx(φ)` with `Θ = (φ, θ, ψ)` = (roll, pitch, yaw).
//! `T(Θ)` maps Euler rates `Θ̇` to the angular velocity expressed in the outer
//! (world) frame: `ω = T(Θ) Θ̇`.

use nalgebra::{Matrix3, Vector3};

/// Rotation about x by `a` radians.
pub fn rot_x(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Rotation about y by `a` radians.
pub fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Rotation about z by `a` radians.
pub fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// `R = Rz(ψ) Ry(θ) Rx(φ)` from `rpy = [φ, θ, ψ]` (radians).
pub fn rpy_to_matrix(rpy: [f64; 3]) -> Matrix3<f64> {
    rot_z(rpy[2]) * rot_y(rpy[1]) * rot_x(rpy[0])
}

/// Roll, pitch, yaw `[φ, θ, ψ]` of a rotation matrix, inverse of [`rpy_to_matrix`].
///
/// Pitch is in `[-π/2, π/2]`, roll and yaw in `(-π, π]`. Pitch is computed with
/// `atan2`, so it stays accurate near ±90°. At the gimbal lock itself (pitch
/// exactly ±90° to machine precision) only `ψ ∓ φ` is defined; roll is then set
/// to 0 and the whole rotation about the vertical is put into yaw.
pub fn matrix_to_rpy(r: &Matrix3<f64>) -> [f64; 3] {
    let cos_pitch = r[(0, 0)].hypot(r[(1, 0)]);
    let pitch = (-r[(2, 0)]).atan2(cos_pitch);
    if cos_pitch > 1e-12 {
        let roll = r[(2, 1)].atan2(r[(2, 2)]);
        let yaw = r[(1, 0)].atan2(r[(0, 0)]);
        [roll, pitch, yaw]
    } else {
        // R = Rz(ψ) Ry(±π/2) Rx(φ): r01 = -sin(ψ ∓ φ), r11 = cos(ψ ∓ φ).
        let yaw = (-r[(0, 1)]).atan2(r[(1, 1)]);
        [0.0, pitch, yaw]
    }
}

/// The skew-symmetric matrix `S(v)` with `S(v) w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `T(Θ)`: maps ZYX Euler rates `[φ̇, θ̇, ψ̇]` to the angular velocity in the outer frame.
///
/// `ω = φ̇ Rz Ry e_x + θ̇ Rz e_y + ψ̇ e_z`; `det T = cos θ`.
pub fn euler_rate_map(rpy: [f64; 3]) -> Matrix3<f64> {
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    Matrix3::new(cy * cp, -sy, 0.0, sy * cp, cy, 0.0, -sp, 0.0, 1.0)
}

/// Settings for inverting `T(Θ)` near its singularity (pitch ±90°).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerInverseSettings {
    /// Below this `|cos θ|` the map counts as near singular and a damped inverse is used.
    pub cos_pitch_threshold: f64,
    /// Damping factor λ reached at `cos θ = 0`; it grows smoothly from 0 at the threshold.
    pub max_damping: f64,
}

impl Default for EulerInverseSettings {
    /// Threshold 0.1 (pitch beyond about ±84.3°), maximum damping 0.1.
    fn default() -> Self {
        Self {
            cos_pitch_threshold: 0.1,
            max_damping: 0.1,
        }
    }
}

/// The inverse of `T(Θ)` together with how it was obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerRateInverse {
    /// `T⁻¹` (exact) or the damped least-squares inverse `(TᵀT + λ²I)⁻¹ Tᵀ`.
    pub matrix: Matrix3<f64>,
    /// `cos θ` of the pitch the map was evaluated at.
    pub cos_pitch: f64,
    /// True when `|cos θ|` was below the threshold and the damped inverse was used.
    pub near_singular: bool,
}

/// Inverse of [`euler_rate_map`]: world angular velocity to ZYX Euler rates.
///
/// Exact (`1/cos θ`) outside the singular neighbourhood; inside it, the damped
/// inverse with `λ² = λ_max² (1 − (cos θ / threshold)²)`, which is continuous at
/// the threshold and never divides by a vanishing cosine.
pub fn euler_rate_map_inv(rpy: [f64; 3], settings: &EulerInverseSettings) -> EulerRateInverse {
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    let eps = settings.cos_pitch_threshold.abs();
    if cp.abs() >= eps && cp != 0.0 {
        // Rows: φ̇ = (cψ ωx + sψ ωy)/cθ; θ̇ = −sψ ωx + cψ ωy; ψ̇ = ωz + sθ φ̇.
        let t = sp / cp;
        let matrix = Matrix3::new(cy / cp, sy / cp, 0.0, -sy, cy, 0.0, cy * t, sy * t, 1.0);
        return EulerRateInverse {
            matrix,
            cos_pitch: cp,
            near_singular: false,
        };
    }
    let ratio = if eps > 0.0 { cp / eps } else { 0.0 };
    let lambda2 = settings.max_damping.powi(2) * (1.0 - ratio * ratio).max(0.0);
    let tm = euler_rate_map(rpy);
    let normal = tm.transpose() * tm + Matrix3::identity() * lambda2;
    // With λ > 0 the normal matrix is positive definite; λ = 0 only when the
    // configured damping is 0, then fall back to the pseudo-inverse.
    let matrix = match normal.try_inverse() {
        Some(inv) if lambda2 > 0.0 => inv * tm.transpose(),
        _ => tm
            .pseudo_inverse(1e-12)
            .unwrap_or_else(|_| Matrix3::zeros()),
    };
    EulerRateInverse {
        matrix,
        cos_pitch: cp,
        near_singular: true,
    }
}
