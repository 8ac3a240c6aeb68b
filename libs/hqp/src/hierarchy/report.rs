//! The final answer: `x` clipped into the box, residuals and active bounds.
//!
//! # Method
//!
//! The levels' `x` may leave the box by solver round-off. It is clipped
//! into the box; the largest violation removed is reported in
//! [`crate::Solution::box_violation`], and a violation above
//! [`crate::Tolerances::clip`] marks a solved answer inaccurate. Each
//! level's residual `sqrt(‖A x − b‖² + ‖violation‖²)` and the active bounds
//! (within [`crate::Tolerances::active`]) are then computed at the clipped
//! `x`. Nothing here allocates once `out` has seen the problem's sizes.

use super::{Hierarchy, c_row_dot, dist};
use crate::{Level, Problem, Solution, Status, Tolerances};

impl Hierarchy {
    /// Writes the clipped `x`, the residuals, the active bounds, the box
    /// violation and the status (`status` of the levels, made inaccurate by
    /// a violation above [`Tolerances::clip`]) into `out`.
    pub(super) fn finish(
        &self,
        prob: &Problem,
        tol: &Tolerances,
        status: Status,
        out: &mut Solution,
    ) {
        let n = prob.n;
        let mut status = status;
        if out.x.len() != n {
            out.x = nalgebra::DVector::zeros(n);
        }
        let mut worst = 0.0_f64;
        for i in 0..n {
            let d = dist(self.x[i], prob.lower[i], prob.upper[i]);
            worst = worst.max(d.abs());
            out.x[i] = self.x[i].clamp(prob.lower[i], prob.upper[i]);
        }
        if worst > tol.clip && status == Status::Solved {
            status = Status::Inaccurate;
        }
        for k in 0..prob.levels.len() {
            out.levels[k].residual_norm = residual(&prob.levels[k], out.x.as_slice());
        }
        out.active_bounds.clear();
        if out.active_bounds.capacity() < n {
            out.active_bounds.reserve(n);
        }
        push_active(prob, out.x.as_slice(), tol.active, &mut out.active_bounds);
        out.status = status;
        out.box_violation = worst;
    }
}

/// `sqrt(‖A x − b‖² + ‖violation‖²)` without allocation.
pub(crate) fn residual(level: &Level, x: &[f64]) -> f64 {
    let n = x.len();
    let rows = level.a.nrows();
    let a = level.a.as_slice();
    let mut s = 0.0;
    for (r, b) in level.b.iter().enumerate() {
        let ax: f64 = x[..n]
            .iter()
            .enumerate()
            .map(|(j, xj)| a[j * rows + r] * xj)
            .sum();
        s += (ax - b).powi(2);
    }
    if let Some(iq) = &level.ineq {
        for r in 0..iq.c.nrows() {
            s += dist(c_row_dot(iq, r, x), iq.lower[r], iq.upper[r]).powi(2);
        }
    }
    s.sqrt()
}

/// Pushes the indices of `x` within `tol·(1+|bound|)` of a finite bound.
pub(crate) fn push_active(p: &Problem, x: &[f64], tol: f64, out: &mut Vec<usize>) {
    let near = |x: f64, b: f64| b.is_finite() && (x - b).abs() <= tol * (1.0 + b.abs());
    let bounds = p.lower.as_slice().iter().zip(p.upper.as_slice());
    for (i, (&xi, (&l, &u))) in x.iter().zip(bounds).enumerate() {
        if near(xi, l) || near(xi, u) {
            out.push(i);
        }
    }
}
