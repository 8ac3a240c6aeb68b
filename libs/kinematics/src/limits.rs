//! Hard joint-limit mode: joint limits as position-dependent velocity bounds.
//!
//! Over one control period `dt`, a joint moving at `q̇` travels `q̇ dt`. Bounding
//! `q̇` by `(q̲ − q)/dt ≤ q̇ ≤ (q̄ − q)/dt` (scaled by a gain in (0, 1]) keeps the
//! next position inside the limits; the result is intersected with the velocity box.

use crate::KinematicsError;

/// Velocity bounds of each joint for the next control period.
#[derive(Debug, Clone, PartialEq)]
pub struct JointRateBounds {
    /// Lower bound of each `q̇_i`, rad/s.
    pub lower: Vec<f64>,
    /// Upper bound of each `q̇_i`, rad/s.
    pub upper: Vec<f64>,
}

/// Turns joint limits into velocity bounds for the next period `dt`.
///
/// For joint `i`: `lower_i = max(q̲̇_i, g (q̲_i − q_i)/dt)` and
/// `upper_i = min(q̇̄_i, g (q̄_i − q_i)/dt)` with the gain `g ∈ (0, 1]`
/// (1 lets a joint reach its limit in one period; smaller values approach it
/// geometrically). A joint already outside a limit may only move back inside:
/// the position bound on that side becomes 0 (no further excursion, no forced
/// return faster than the velocity box allows). If the velocity box itself
/// excludes the position-safe range (a box that does not contain 0), the
/// position bound wins and `lower == upper` at that bound. The result always
/// has `lower_i ≤ upper_i`.
///
/// Errors: length mismatch, non-finite input, `q̲ > q̄`, `q̲̇ > q̇̄`, `dt ≤ 0`,
/// gain outside (0, 1].
pub fn joint_limit_rate_bounds(
    q: &[f64],
    q_min: &[f64],
    q_max: &[f64],
    qdot_min: &[f64],
    qdot_max: &[f64],
    dt: f64,
    gain: f64,
) -> Result<JointRateBounds, KinematicsError> {
    let n = q.len();
    for (what, v) in [
        ("q", q),
        ("q_min", q_min),
        ("q_max", q_max),
        ("qdot_min", qdot_min),
        ("qdot_max", qdot_max),
    ] {
        if v.len() != n {
            return Err(KinematicsError::DimensionMismatch {
                what,
                expected: n,
                got: v.len(),
            });
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(KinematicsError::NonFinite(what));
        }
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(KinematicsError::InvalidParameter("dt must be positive"));
    }
    if !(gain.is_finite() && gain > 0.0 && gain <= 1.0) {
        return Err(KinematicsError::InvalidParameter("gain must be in (0, 1]"));
    }
    let mut lower = Vec::with_capacity(n);
    let mut upper = Vec::with_capacity(n);
    for i in 0..n {
        if q_min[i] > q_max[i] || qdot_min[i] > qdot_max[i] {
            return Err(KinematicsError::InvalidLimits { joint: i });
        }
        // Position-derived bounds; outside a limit only the way back is open.
        let pos_lo = if q[i] < q_min[i] {
            0.0
        } else {
            gain * (q_min[i] - q[i]) / dt
        };
        let pos_hi = if q[i] > q_max[i] {
            0.0
        } else {
            gain * (q_max[i] - q[i]) / dt
        };
        // pos_lo ≤ 0 ≤ pos_hi except outside a limit where one side is 0 and the
        // other has the sign of the way back; in every case pos_lo ≤ pos_hi.
        let mut lo = qdot_min[i].max(pos_lo);
        let mut hi = qdot_max[i].min(pos_hi);
        if lo > hi {
            // Only possible when the velocity box misses [pos_lo, pos_hi]:
            // keep the position-safe side.
            if qdot_min[i] > pos_hi {
                lo = pos_hi;
                hi = pos_hi;
            } else {
                lo = pos_lo;
                hi = pos_lo;
            }
        }
        lower.push(lo);
        upper.push(hi);
    }
    Ok(JointRateBounds { lower, upper })
}
