//! The two baselines that strict priority is measured against.
//!
//! * Weighted QP: one clarabel QP over `Σ w_k (‖A_k x − b_k‖² + ‖v_k‖²)`
//!   with the box (and `l ≤ C x − v ≤ u`), plus a tiny `w_reg ‖x‖²`.
//! * NSB: null-space projection with damped pseudo-inverses, the classic
//!   task-priority recursion. It knows no box and no inequality rows;
//!   variables with `lower == upper` are held (they are locked, not
//!   bounded). The box violation of its answer is reported, never clipped.

// Dense kernels index several buffers with one loop variable.
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use nalgebra::{DMatrix, DVector};

use crate::active_set::{QpOutcome, QpResult, QpWork};
use crate::hierarchy::{Guess, push_active, residual};
use crate::linalg::{ThinSvd, svd};
use crate::lsqp::IpmGuess;
use crate::{BackendKind, Error, LevelReport, LevelStatus, Problem, Solution, Status, Tolerances};

/// Settings of the weighted QP.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightedOptions {
    /// Weight of each level; levels past the end continue the ratio of the
    /// last two (or `1e-2` per level).
    pub weights: Vec<f64>,
    /// Weight of `‖x‖²` that makes the answer unique, relative to the
    /// smallest level weight.
    pub regularization: f64,
    /// Tolerances (rank cut, active-bound report).
    pub tol: Tolerances,
}

impl Default for WeightedOptions {
    fn default() -> Self {
        Self {
            weights: vec![1.0, 1e-2, 1e-4],
            regularization: 1e-8,
            tol: Tolerances::default(),
        }
    }
}

impl WeightedOptions {
    /// Weight of level `k`.
    pub fn weight(&self, k: usize) -> f64 {
        let w = &self.weights;
        match w.len() {
            0 => 1e-2_f64.powi(k as i32),
            len if k < len => w[k],
            1 => w[0] * 1e-2_f64.powi(k as i32),
            len => {
                let ratio = if w[len - 2] != 0.0 {
                    w[len - 1] / w[len - 2]
                } else {
                    1e-2
                };
                w[len - 1] * ratio.powi((k + 1 - len) as i32)
            }
        }
    }
}

/// One weighted QP over all levels, through clarabel.
#[derive(Default)]
pub struct WeightedQp {
    qp: QpWork,
    ipm: IpmGuess,
}

impl std::fmt::Debug for WeightedQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WeightedQp").finish()
    }
}

/// The variables a baseline solves for, and its starting point.
struct FreeVars {
    /// Indices of the variables with `lower != upper`.
    free: Vec<usize>,
    /// Fixed variables at their value, the free ones at 0.
    x0: DVector<f64>,
}

fn free_vars(p: &Problem) -> FreeVars {
    let free: Vec<usize> = (0..p.n).filter(|&i| p.lower[i] != p.upper[i]).collect();
    let x0 = DVector::from_fn(p.n, |i, _| {
        if p.lower[i] == p.upper[i] {
            p.lower[i]
        } else {
            0.0
        }
    });
    FreeVars { free, x0 }
}

impl WeightedQp {
    /// A solver with an empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Solves the weighted problem.
    pub fn solve(&mut self, p: &Problem, opts: &WeightedOptions) -> Result<Solution, Error> {
        p.validate()?;
        let start = Instant::now();
        let FreeVars { free, x0 } = free_vars(p);
        let nf = free.len();
        let nv = p.total_ineq_rows();
        let ny = nf + nv;
        let mf: usize = p.levels.iter().map(|l| l.a.nrows()).sum::<usize>() + nv + nf;
        let mut mi = 0;
        for l in &p.levels {
            if let Some(iq) = &l.ineq {
                mi += iq.upper.iter().filter(|u| u.is_finite()).count()
                    + iq.lower.iter().filter(|u| u.is_finite()).count();
            }
        }
        for &i in &free {
            mi += usize::from(p.upper[i].is_finite()) + usize::from(p.lower[i].is_finite());
        }
        let qp = &mut self.qp;
        qp.reset(ny, mf, mi);
        qp.tol = opts.tol;
        let mut x = x0.clone();
        for &i in &free {
            x[i] = 0.0_f64.clamp(p.lower[i], p.upper[i]);
        }
        let (mut o, mut v, mut gi) = (0, 0, 0);
        for (k, l) in p.levels.iter().enumerate() {
            let sw = opts.weight(k).max(0.0).sqrt();
            let ax0 = &l.a * &x0;
            for r in 0..l.a.nrows() {
                for (j, &i) in free.iter().enumerate() {
                    qp.set_f(o, j, sw * l.a[(r, i)]);
                }
                qp.obj_target[o] = sw * (l.b[r] - ax0[r]);
                o += 1;
            }
            if let Some(iq) = &l.ineq {
                let cx0 = &iq.c * &x0;
                let cx = &iq.c * &x;
                for r in 0..iq.c.nrows() {
                    qp.set_f(o, nf + v, sw);
                    o += 1;
                    qp.y[nf + v] = dist(cx[r], iq.lower[r], iq.upper[r]);
                    for (upper, bound) in [(true, iq.upper[r]), (false, iq.lower[r])] {
                        if !bound.is_finite() {
                            continue;
                        }
                        let sg = if upper { 1.0 } else { -1.0 };
                        for (j, &i) in free.iter().enumerate() {
                            qp.set_g(gi, j, sg * iq.c[(r, i)]);
                        }
                        qp.set_g(gi, nf + v, -sg);
                        qp.ineq_bound[gi] = sg * (bound - cx0[r]);
                        gi += 1;
                    }
                    v += 1;
                }
            }
        }
        let wmin = (0..p.levels.len())
            .map(|k| opts.weight(k))
            .fold(1.0_f64, f64::min);
        let sr = (opts.regularization * wmin).max(0.0).sqrt();
        for j in 0..nf {
            qp.set_f(o + j, j, sr);
        }
        for (j, &i) in free.iter().enumerate() {
            qp.y[j] = x[i];
            for (upper, bound) in [(true, p.upper[i]), (false, p.lower[i])] {
                if !bound.is_finite() {
                    continue;
                }
                let sg = if upper { 1.0 } else { -1.0 };
                qp.set_g(gi, j, sg);
                qp.ineq_bound[gi] = sg * bound;
                gi += 1;
            }
        }
        let info = self.ipm.guess(0, qp, &[]);
        let QpResult {
            outcome,
            iterations: iters,
        } = qp.solve(200, &mut vec![0.0; ny]);
        let mut exact = outcome == QpOutcome::Optimal;
        if let Some(r) = info.reference_objective
            && qp.objective() > r + opts.tol.reference_objective * (1.0 + r.abs())
        {
            exact = false;
        }
        for (j, &i) in free.iter().enumerate() {
            x[i] = qp.y[j];
        }
        let violation = clip_into_box(p, &mut x);
        let status = if outcome != QpOutcome::Optimal {
            Status::Failed
        } else if !exact || violation > opts.tol.clip {
            Status::Inaccurate
        } else {
            Status::Solved
        };
        let lstatus = match status {
            Status::Solved => LevelStatus::Solved,
            Status::Inaccurate => LevelStatus::Inaccurate,
            Status::Failed => LevelStatus::Failed,
        };
        let ab = active_bounds(p, &x, opts.tol.active);
        let levels = p
            .levels
            .iter()
            .map(|l| LevelReport {
                residual_norm: residual(l, x.as_slice()),
                active_bounds: ab.clone(),
                status: lstatus,
                iterations: iters + info.iterations,
            })
            .collect();
        Ok(Solution {
            x,
            levels,
            active_bounds: ab,
            status,
            solve_time: start.elapsed(),
            backend: BackendKind::Weighted,
            fallbacks: 0,
            box_violation: violation,
        })
    }
}

fn dist(x: f64, l: f64, u: f64) -> f64 {
    if x < l {
        x - l
    } else if x > u {
        x - u
    } else {
        0.0
    }
}

fn active_bounds(p: &Problem, x: &DVector<f64>, tol: f64) -> Vec<usize> {
    let mut v = Vec::new();
    push_active(p, x.as_slice(), tol, &mut v);
    v
}

fn clip_into_box(p: &Problem, x: &mut DVector<f64>) -> f64 {
    let mut worst = 0.0_f64;
    for i in 0..p.n {
        worst = worst.max(dist(x[i], p.lower[i], p.upper[i]).abs());
        x[i] = x[i].clamp(p.lower[i], p.upper[i]);
    }
    worst
}

/// Settings of the null-space projection baseline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NsbOptions {
    /// Damping `λ` of the pseudo-inverses `Jᵀ(JJᵀ + λ²I)⁻¹`.
    pub damping: f64,
    /// Tolerances (rank cut of the projectors, active-bound report).
    pub tol: Tolerances,
}

impl Default for NsbOptions {
    fn default() -> Self {
        Self {
            damping: 1e-6,
            tol: Tolerances::default(),
        }
    }
}

/// The damped pseudo-inverse of a projected task matrix and the exact,
/// rank-cut projector onto its row space.
struct DampedPinv {
    /// `Jᵀ(JJᵀ + λ²I)⁻¹` over the kept singular values (n × m): the step.
    step: DMatrix<f64>,
    /// `J⁺J` over the kept singular values (n × n), undamped.
    projector: DMatrix<f64>,
}

/// Damped pseudo-inverse (step) and the exact, rank-cut projector part
/// `J⁺J` of `j`.
fn damped_pinv(j: &DMatrix<f64>, damping: f64, tol: &Tolerances) -> DampedPinv {
    let (m, n) = j.shape();
    if m == 0 {
        return DampedPinv {
            step: DMatrix::zeros(n, 0),
            projector: DMatrix::zeros(n, n),
        };
    }
    let ThinSvd { w, sigma, v } = svd(j, tol.jacobi_rotation);
    let smax = sigma.iter().fold(0.0_f64, |a, &b| a.max(b));
    let mut pinv = DMatrix::zeros(n, m);
    let mut proj = DMatrix::zeros(n, n);
    for (i, &s) in sigma.iter().enumerate() {
        if s <= tol.rank * smax.max(1.0) {
            continue;
        }
        let vi = v.column(i);
        let ui = w.column(i) / s;
        pinv += (s / (s * s + damping * damping)) * vi * ui.transpose();
        proj += vi * vi.transpose();
    }
    DampedPinv {
        step: pinv,
        projector: proj,
    }
}

/// Classic null-space-based task priority: `x_k = x_{k−1} + (A_k N)⁺ (b_k − A_k x_{k−1})`,
/// `N ← N − (A_k N)⁺(A_k N)`.
pub fn solve_nsb(p: &Problem, opts: &NsbOptions) -> Result<Solution, Error> {
    p.validate()?;
    let start = Instant::now();
    let n = p.n;
    let FreeVars { free, x0: mut x } = free_vars(p);
    let mut nproj = DMatrix::zeros(n, n);
    for &i in &free {
        nproj[(i, i)] = 1.0;
    }
    let mut levels = Vec::with_capacity(p.levels.len());
    for l in &p.levels {
        let jn = &l.a * &nproj;
        let DampedPinv { step, projector } = damped_pinv(&jn, opts.damping, &opts.tol);
        x += &nproj * (&step * (&l.b - &l.a * &x));
        nproj = &nproj - &nproj * projector;
        levels.push(LevelReport {
            active_bounds: Vec::new(),
            status: LevelStatus::Solved,
            ..Default::default()
        });
    }
    let violation = (0..n)
        .map(|i| {
            if x[i] < p.lower[i] {
                p.lower[i] - x[i]
            } else if x[i] > p.upper[i] {
                x[i] - p.upper[i]
            } else {
                0.0
            }
        })
        .fold(0.0_f64, f64::max);
    let ab = active_bounds(p, &x, opts.tol.active);
    for (r, l) in levels.iter_mut().zip(&p.levels) {
        r.residual_norm = residual(l, x.as_slice());
        r.active_bounds = ab.clone();
    }
    Ok(Solution {
        x,
        levels,
        active_bounds: ab,
        status: Status::Solved,
        solve_time: start.elapsed(),
        backend: BackendKind::Nsb,
        fallbacks: 0,
        box_violation: violation,
    })
}
