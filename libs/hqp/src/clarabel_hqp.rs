//! Strict-priority HQP over clarabel.
//!
//! Each level is solved in the null space of everything the levels above
//! fixed: their task rows, their violated or strongly active inequality
//! rows, and their strongly active bounds. With `x = x₀ + N z` (`N` an
//! orthonormal basis of that null space, from an SVD with a stated
//! tolerance) a level can never change a higher level's residual, however
//! dependent the higher rows are, and clarabel only ever sees the level's
//! own least squares, the box rows that can still move and the inequality
//! rows carried from above. The interior-point answer is polished by an
//! active-set step so that it is exact.

use std::time::Instant;

use nalgebra::{DMatrix, DVector};

use crate::linalg::null_space;
use crate::lsqp::{CachedQp, solve_lsqp};
use crate::{
    BackendKind, Error, LevelReport, LevelStatus, Options, Problem, Regularization, Solution,
    Status,
};

/// Which constraint an inequality row of a level QP stands for.
#[derive(Debug, Clone, Copy)]
enum Tag {
    /// Box bound of variable `i` (`upper` or lower side).
    Box { i: usize, upper: bool },
    /// Row `r` of the level's own inequality block.
    Own,
    /// Row `r` of level `k`'s inequality block, carried from above.
    Carried { k: usize, r: usize },
}

/// Strict-priority HQP through clarabel. Keeps one clarabel solver per
/// level and reuses it (`update_*`) while the level's shape is unchanged.
#[derive(Default)]
pub struct ClarabelHqp {
    cache: Vec<Option<CachedQp>>,
}

impl std::fmt::Debug for ClarabelHqp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelHqp")
            .field("levels_cached", &self.cache.len())
            .finish()
    }
}

fn row_norm(m: &DMatrix<f64>, r: usize) -> f64 {
    m.row(r).norm()
}

fn box_dist(x: f64, l: f64, u: f64) -> f64 {
    if x < l {
        x - l
    } else if x > u {
        x - u
    } else {
        0.0
    }
}

/// `sqrt(‖A x − b‖² + ‖violation‖²)` of a level at `x`.
pub(crate) fn level_residual(level: &crate::Level, x: &DVector<f64>) -> f64 {
    let mut s = (&level.a * x - &level.b).norm_squared();
    if let Some(iq) = &level.ineq {
        let cx = &iq.c * x;
        for r in 0..cx.len() {
            s += box_dist(cx[r], iq.lower[r], iq.upper[r]).powi(2);
        }
    }
    s.sqrt()
}

/// Indices of `x` within `tol·(1+|bound|)` of a finite bound.
pub(crate) fn active_bounds(p: &Problem, x: &DVector<f64>, tol: f64) -> Vec<usize> {
    (0..p.n)
        .filter(|&i| {
            let (l, u) = (p.lower[i], p.upper[i]);
            (l.is_finite() && (x[i] - l).abs() <= tol * (1.0 + l.abs()))
                || (u.is_finite() && (x[i] - u).abs() <= tol * (1.0 + u.abs()))
        })
        .collect()
}

/// Clips `x` into the box; returns the largest violation that was removed.
pub(crate) fn clip_into_box(p: &Problem, x: &mut DVector<f64>) -> f64 {
    let mut worst = 0.0_f64;
    for i in 0..p.n {
        let d = box_dist(x[i], p.lower[i], p.upper[i]);
        worst = worst.max(d.abs());
        x[i] = x[i].clamp(p.lower[i], p.upper[i]);
    }
    worst
}

impl ClarabelHqp {
    /// A solver with an empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Solves `p` by strict priority. `x_prev` is the reference of
    /// [`Regularization::TowardPrevious`] (ignored otherwise).
    pub fn solve(
        &mut self,
        p: &Problem,
        opts: &Options,
        x_prev: Option<&DVector<f64>>,
    ) -> Result<Solution, Error> {
        p.validate()?;
        let start = Instant::now();
        let n = p.n;
        let tol = opts.tol;
        let nlev = p.levels.len();
        let total_levels = nlev + usize::from(opts.regularization != Regularization::Off);
        if self.cache.len() < total_levels {
            self.cache.resize_with(total_levels, || None);
        }

        // Fixed variables (lower == upper) first: they form the initial null space.
        let mut x0 = DVector::from_fn(n, |i, _| 0.0_f64.clamp(p.lower[i], p.upper[i]));
        let mut fixed = vec![false; n];
        for i in 0..n {
            if p.lower[i] == p.upper[i] {
                fixed[i] = true;
                x0[i] = p.lower[i];
            }
        }
        let free: Vec<usize> = (0..n).filter(|&i| !fixed[i]).collect();
        let mut nb = DMatrix::from_fn(n, free.len(), |i, j| if free[j] == i { 1.0 } else { 0.0 });
        let mut carried: Vec<(usize, usize)> = Vec::new();
        let mut reports = Vec::with_capacity(nlev);
        let mut status = Status::Solved;
        let reg_level;
        let levels: Vec<&crate::Level> = {
            let mut v: Vec<&crate::Level> = p.levels.iter().collect();
            reg_level = match opts.regularization {
                Regularization::Off => None,
                Regularization::MinNorm => Some(crate::Level::new(
                    DMatrix::identity(n, n),
                    DVector::zeros(n),
                )),
                Regularization::TowardPrevious => {
                    let b = match x_prev {
                        Some(xp) if xp.len() == n => xp.clone(),
                        _ => DVector::zeros(n),
                    };
                    Some(crate::Level::new(DMatrix::identity(n, n), b))
                }
            };
            if let Some(r) = &reg_level {
                v.push(r);
            }
            v
        };

        for (k, level) in levels.iter().enumerate() {
            let pdim = nb.ncols();
            let mut report = LevelReport::default();
            // Objective rows that can still move.
            let an = &level.a * &nb;
            let d_all = &level.b - &level.a * &x0;
            let obj_rows: Vec<usize> = (0..level.a.nrows())
                .filter(|&r| {
                    let nr = row_norm(&level.a, r);
                    nr > 0.0 && row_norm(&an, r) > tol.rank * nr
                })
                .collect();
            // Own inequality rows that can still move and have a finite side.
            let (own_rows, cn) = match &level.ineq {
                Some(iq) => {
                    let cn = &iq.c * &nb;
                    let rows: Vec<usize> = (0..iq.c.nrows())
                        .filter(|&r| {
                            let nr = row_norm(&iq.c, r);
                            nr > 0.0
                                && row_norm(&cn, r) > tol.rank * nr
                                && (iq.lower[r].is_finite() || iq.upper[r].is_finite())
                        })
                        .collect();
                    (rows, cn)
                }
                None => (Vec::new(), DMatrix::zeros(0, pdim)),
            };
            let nv = own_rows.len();
            if pdim == 0 || (obj_rows.is_empty() && nv == 0) {
                report.status = LevelStatus::Skipped;
                report.active_bounds = active_bounds(p, &x0, tol.active);
                if k < nlev {
                    self.carry_down(p, k, &x0, &mut carried, tol.active);
                    reports.push(report);
                }
                continue;
            }
            let ny = pdim + nv;
            // Objective ½‖F y − f‖², y = (z, v).
            let mut fm = DMatrix::zeros(obj_rows.len() + nv, ny);
            let mut f = DVector::zeros(obj_rows.len() + nv);
            for (o, &r) in obj_rows.iter().enumerate() {
                fm.view_mut((o, 0), (1, pdim)).copy_from(&an.row(r));
                f[o] = d_all[r];
            }
            for j in 0..nv {
                fm[(obj_rows.len() + j, pdim + j)] = 1.0;
            }
            // Inequality rows G y ≤ h.
            let mut grows: Vec<(Vec<f64>, f64, Tag)> = Vec::new();
            if let Some(iq) = &level.ineq {
                let cx0 = &iq.c * &x0;
                for (j, &r) in own_rows.iter().enumerate() {
                    let mut row: Vec<f64> = cn.row(r).iter().copied().collect();
                    row.resize(ny, 0.0);
                    if iq.upper[r].is_finite() {
                        let mut g = row.clone();
                        g[pdim + j] = -1.0;
                        grows.push((g, iq.upper[r] - cx0[r], Tag::Own));
                    }
                    if iq.lower[r].is_finite() {
                        let mut g: Vec<f64> = row.iter().map(|v| -v).collect();
                        g[pdim + j] = 1.0;
                        grows.push((g, cx0[r] - iq.lower[r], Tag::Own));
                    }
                }
            }
            for &i in &free {
                if fixed[i] {
                    continue;
                }
                let ni = nb.row(i);
                if ni.norm() <= tol.rank {
                    continue;
                }
                let mut row: Vec<f64> = ni.iter().copied().collect();
                row.resize(ny, 0.0);
                if p.upper[i].is_finite() {
                    grows.push((row.clone(), p.upper[i] - x0[i], Tag::Box { i, upper: true }));
                }
                if p.lower[i].is_finite() {
                    grows.push((
                        row.iter().map(|v| -v).collect(),
                        x0[i] - p.lower[i],
                        Tag::Box { i, upper: false },
                    ));
                }
            }
            for &(kk, r) in &carried {
                let Some(iq) = &p.levels[kk].ineq else {
                    continue;
                };
                let crow = iq.c.row(r);
                let cnr = crow * &nb;
                if cnr.norm() <= tol.rank * crow.norm() {
                    continue;
                }
                let cx = (crow * &x0)[0];
                let mut row: Vec<f64> = cnr.iter().copied().collect();
                row.resize(ny, 0.0);
                if iq.upper[r].is_finite() {
                    grows.push((row.clone(), iq.upper[r] - cx, Tag::Carried { k: kk, r }));
                }
                if iq.lower[r].is_finite() {
                    grows.push((
                        row.iter().map(|v| -v).collect(),
                        cx - iq.lower[r],
                        Tag::Carried { k: kk, r },
                    ));
                }
            }
            let g = DMatrix::from_fn(grows.len(), ny, |i, j| grows[i].0[j]);
            let h = DVector::from_fn(grows.len(), |i, _| grows[i].1);
            let res = solve_lsqp(&mut self.cache[k], &fm, &f, &g, &h, tol.rank);
            report.iterations = res.iterations;
            report.status = if !res.ok {
                LevelStatus::Failed
            } else if res.exact {
                LevelStatus::Solved
            } else {
                LevelStatus::Inaccurate
            };
            if !res.ok {
                status = Status::Failed;
                report.active_bounds = active_bounds(p, &x0, tol.active);
                if k < nlev {
                    reports.push(report);
                }
                // Keep the higher levels' answer; lower levels still run.
                if k < nlev {
                    self.carry_down(p, k, &x0, &mut carried, tol.active);
                    let rows = level_rows(level, &x0, &[], tol.active);
                    nb = shrink(&nb, &rows, tol.rank);
                }
                continue;
            }
            if !res.exact && status == Status::Solved {
                status = Status::Inaccurate;
            }
            let z = res.y.rows(0, pdim).into_owned();
            x0 += &nb * z;
            if k >= nlev {
                break;
            }
            // Strongly active rows become equalities for the levels below.
            let mscale = 1.0 + (fm.transpose() * &f).amax() + fm.norm_squared();
            let mut pinned_unit: Vec<usize> = Vec::new();
            let mut pinned_carried: Vec<(usize, usize)> = Vec::new();
            for (ri, (_, _, tag)) in grows.iter().enumerate() {
                if res.lambda[ri] <= tol.multiplier * mscale {
                    continue;
                }
                match *tag {
                    Tag::Box { i, upper } => {
                        fixed[i] = true;
                        x0[i] = if upper { p.upper[i] } else { p.lower[i] };
                        pinned_unit.push(i);
                    }
                    Tag::Carried { k, r } => pinned_carried.push((k, r)),
                    Tag::Own => {}
                }
            }
            carried.retain(|kr| !pinned_carried.contains(kr));
            report.active_bounds = active_bounds(p, &x0, tol.active);
            reports.push(report);
            // Own rows: violated ones are pinned, the others carried down.
            let mut rows = level_rows(level, &x0, &pinned_unit, tol.active);
            for &(kk, r) in &pinned_carried {
                if let Some(iq) = &p.levels[kk].ineq {
                    rows.push(iq.c.row(r).iter().copied().collect());
                }
            }
            self.carry_down(p, k, &x0, &mut carried, tol.active);
            nb = shrink(&nb, &rows, tol.rank);
        }

        let mut x = x0;
        let violation = clip_into_box(p, &mut x);
        if violation > tol.clip && status == Status::Solved {
            status = Status::Inaccurate;
        }
        for (k, r) in reports.iter_mut().enumerate() {
            r.residual_norm = level_residual(&p.levels[k], &x);
        }
        Ok(Solution {
            active_bounds: active_bounds(p, &x, tol.active),
            x,
            levels: reports,
            status,
            solve_time: start.elapsed(),
            backend: BackendKind::Clarabel,
            fallbacks: 0,
            box_violation: violation,
        })
    }

    /// Adds level `k`'s satisfied inequality rows to the carried list.
    fn carry_down(
        &self,
        p: &Problem,
        k: usize,
        x: &DVector<f64>,
        carried: &mut Vec<(usize, usize)>,
        tol: f64,
    ) {
        if let Some(iq) = &p.levels[k].ineq {
            let cx = &iq.c * x;
            for r in 0..iq.c.nrows() {
                let viol = box_dist(cx[r], iq.lower[r], iq.upper[r]);
                let equality = iq.upper[r] - iq.lower[r] <= tol * (1.0 + iq.upper[r].abs());
                if viol.abs() <= tol * (1.0 + cx[r].abs()) && !equality {
                    carried.push((k, r));
                }
            }
        }
    }
}

/// Rows (x-space) that a solved level fixes: its task rows, its violated
/// or equality inequality rows, and unit rows of newly fixed variables.
fn level_rows(level: &crate::Level, x: &DVector<f64>, units: &[usize], tol: f64) -> Vec<Vec<f64>> {
    let n = x.len();
    let mut rows: Vec<Vec<f64>> = (0..level.a.nrows())
        .map(|r| level.a.row(r).iter().copied().collect())
        .collect();
    if let Some(iq) = &level.ineq {
        let cx = &iq.c * x;
        for r in 0..iq.c.nrows() {
            let viol = box_dist(cx[r], iq.lower[r], iq.upper[r]);
            let equality = iq.upper[r] - iq.lower[r] <= tol * (1.0 + iq.upper[r].abs());
            if viol.abs() > tol * (1.0 + cx[r].abs()) || equality {
                rows.push(iq.c.row(r).iter().copied().collect());
            }
        }
    }
    for &i in units {
        let mut e = vec![0.0; n];
        e[i] = 1.0;
        rows.push(e);
    }
    rows
}

/// `N ← N · null(R N)` with the rows of `R` normalised (all-zero rows dropped).
fn shrink(nb: &DMatrix<f64>, rows: &[Vec<f64>], rank_tol: f64) -> DMatrix<f64> {
    let n = nb.nrows();
    let keep: Vec<&Vec<f64>> = rows
        .iter()
        .filter(|r| r.iter().any(|&v| v != 0.0))
        .collect();
    if keep.is_empty() || nb.ncols() == 0 {
        return nb.clone();
    }
    let r = DMatrix::from_fn(keep.len(), n, |i, j| {
        let nr = keep[i].iter().map(|v| v * v).sum::<f64>().sqrt();
        keep[i][j] / nr
    });
    let rn = r * nb;
    nb * null_space(&rn, rank_tol)
}
