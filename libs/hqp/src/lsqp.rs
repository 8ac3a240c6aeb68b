//! Clarabel as an interior-point engine for the level QPs: it solves
//! `min ½‖F y − f‖²`, `G y ≤ h` and hands its active set (rows whose dual
//! exceeds their slack) to the active-set kernel, which finishes exactly
//! and is checked against the interior-point objective.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;

use crate::active_set::QpWork;
use crate::hierarchy::{Guess, GuessInfo, Tag};

/// A clarabel solver kept for reuse while the problem shape stays the same.
pub(crate) struct CachedQp {
    rows: usize,
    cols: usize,
    solver: DefaultSolver<f64>,
}

fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(200)
        .build()
        .unwrap_or_default()
}

/// Dense upper triangle of `P` in CSC, explicit zeros kept (fixed pattern).
fn csc_upper(p: &DMatrix<f64>) -> CscMatrix<f64> {
    let n = p.ncols();
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(p[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

/// Dense `A` in CSC, explicit zeros kept (fixed pattern).
fn csc_full(a: &DMatrix<f64>) -> CscMatrix<f64> {
    let (m, n) = a.shape();
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::with_capacity(m * n);
    let mut nzval = Vec::with_capacity(m * n);
    colptr.push(0);
    for j in 0..n {
        for i in 0..m {
            rowval.push(i);
            nzval.push(a[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// Result of one interior-point solve.
pub(crate) struct IpmResult {
    /// Primal solution.
    pub y: Vec<f64>,
    /// Duals of the inequality rows.
    pub z: Vec<f64>,
    /// Slacks of the inequality rows.
    pub s: Vec<f64>,
    /// Clarabel's status.
    pub status: SolverStatus,
    /// Iterations.
    pub iterations: u32,
}

/// Solves the QP in `qp` with clarabel, reusing `cache` when the shape matches.
pub(crate) fn run_ipm(cache: &mut Option<CachedQp>, qp: &QpWork) -> Option<IpmResult> {
    let (ny, mf, mi) = (qp.n_vars, qp.n_obj_rows, qp.n_ineq_rows);
    let fm = DMatrix::from_column_slice(mf, ny, &qp.obj_matrix[..mf * ny]);
    let f = nalgebra::DVector::from_column_slice(&qp.obj_target[..mf]);
    let g = DMatrix::from_row_slice(mi, ny, &qp.ineq_matrix[..mi * ny]);
    let p = fm.transpose() * &fm;
    let q: Vec<f64> = (-(fm.transpose() * f)).iter().copied().collect();
    let h: Vec<f64> = qp.ineq_bound[..mi].to_vec();
    let pc = csc_upper(&p);
    let ac = csc_full(&g);
    let mut updated = false;
    if let Some(c) = cache.as_mut()
        && c.rows == mi
        && c.cols == ny
    {
        updated = c.solver.update_P(&pc.nzval).is_ok()
            && c.solver.update_q(&q).is_ok()
            && c.solver.update_A(&ac.nzval).is_ok()
            && c.solver.update_b(&h).is_ok();
    }
    if !updated {
        let cones = [SupportedConeT::NonnegativeConeT(mi)];
        let solver = DefaultSolver::new(&pc, &q, &ac, &h, &cones, settings()).ok()?;
        *cache = Some(CachedQp {
            rows: mi,
            cols: ny,
            solver,
        });
    }
    let c = cache.as_mut()?;
    c.solver.solve();
    let sol = &c.solver.solution;
    Some(IpmResult {
        y: sol.x.clone(),
        z: sol.z.clone(),
        s: sol.s.clone(),
        status: sol.status,
        iterations: sol.iterations,
    })
}

/// Interior-point guesses of the working set, one cached solver per level.
#[derive(Default)]
pub(crate) struct IpmGuess {
    cache: Vec<Option<CachedQp>>,
    /// Levels whose interior-point solve failed in the last run.
    pub failures: u32,
}

impl Guess for IpmGuess {
    fn guess(&mut self, level: usize, qp: &mut QpWork, _tags: &[Tag]) -> GuessInfo {
        if qp.n_ineq_rows == 0 {
            return GuessInfo::default();
        }
        while self.cache.len() <= level {
            self.cache.push(None);
        }
        let Some(res) = run_ipm(&mut self.cache[level], qp) else {
            self.failures += 1;
            return GuessInfo::default();
        };
        if !matches!(
            res.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) {
            self.failures += 1;
            return GuessInfo {
                iterations: res.iterations,
                reference_objective: None,
            };
        }
        for i in 0..qp.n_ineq_rows {
            if res.z[i] > res.s[i] && qp.working_set.len() < qp.n_vars {
                qp.working_set.push(i);
            }
        }
        let (ny, mf) = (qp.n_vars, qp.n_obj_rows);
        let mut obj = 0.0;
        for i in 0..mf {
            let fy: f64 = (0..ny).map(|j| qp.obj_matrix[j * mf + i] * res.y[j]).sum();
            obj += (fy - qp.obj_target[i]).powi(2);
        }
        GuessInfo {
            iterations: res.iterations,
            reference_objective: Some(0.5 * obj),
        }
    }

    fn remember(&mut self, _level: usize, _qp: &QpWork, _tags: &[Tag]) {}
}
