//! The front end: one solver object per control loop, backend selectable.

use crate::{
    BackendKind, ClarabelHqp, Error, NativeHqp, NsbOptions, Options, Problem, Solution, Status,
    WeightedOptions, WeightedQp, solve_nsb,
};

/// A reusable solver. Keep one per control loop: it holds the backends'
/// workspaces, the previous answer (warm start and
/// [`crate::Regularization::TowardPrevious`]) and the fallback counter.
///
/// With [`BackendKind::Native`], a cycle whose native solve fails (a level
/// past the iteration cap) is solved again by clarabel; the solution then
/// says `backend: Clarabel` and [`Solver::fallbacks`] counts it.
#[derive(Debug)]
pub struct Solver {
    /// Which backend solves.
    pub backend: BackendKind,
    /// HQP options (regularising level, tolerances, iteration cap).
    pub options: Options,
    /// Settings of the weighted baseline.
    pub weighted_options: WeightedOptions,
    /// Settings of the NSB baseline.
    pub nsb_options: NsbOptions,
    native: NativeHqp,
    clarabel: ClarabelHqp,
    weighted: WeightedQp,
    x_prev: Vec<f64>,
    fallbacks: u64,
}

impl Default for Solver {
    fn default() -> Self {
        Self::new(BackendKind::Native)
    }
}

impl Solver {
    /// A solver for `backend` with default options.
    pub fn new(backend: BackendKind) -> Self {
        Self::with_options(backend, Options::default())
    }

    /// A solver for `backend` with the given HQP options.
    pub fn with_options(backend: BackendKind, options: Options) -> Self {
        Self {
            backend,
            options,
            weighted_options: WeightedOptions::default(),
            nsb_options: NsbOptions::default(),
            native: NativeHqp::new(),
            clarabel: ClarabelHqp::new(),
            weighted: WeightedQp::new(),
            x_prev: Vec::new(),
            fallbacks: 0,
        }
    }

    /// How many cycles fell back from the native backend to clarabel.
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// Forgets the previous answer and the warm start.
    pub fn reset(&mut self) {
        self.x_prev.clear();
        self.native.reset();
    }

    /// Solves `p` with the selected backend.
    pub fn solve(&mut self, p: &Problem) -> Result<Solution, Error> {
        let mut out = Solution::default();
        self.solve_into(p, &mut out)?;
        Ok(out)
    }

    /// Solves `p` into `out`, reusing its buffers. With the native backend
    /// this does not allocate once the solver has seen the problem's sizes
    /// (unless it falls back to clarabel).
    pub fn solve_into(&mut self, p: &Problem, out: &mut Solution) -> Result<(), Error> {
        let x_prev = if self.x_prev.len() == p.n {
            Some(&self.x_prev[..])
        } else {
            None
        };
        match self.backend {
            BackendKind::Native => {
                let st = self.native.solve_into(p, &self.options, x_prev, out)?;
                if st == Status::Failed {
                    self.fallbacks += 1;
                    self.native.reset();
                    self.clarabel.solve_into(p, &self.options, x_prev, out)?;
                }
            }
            BackendKind::Clarabel => self.clarabel.solve_into(p, &self.options, x_prev, out)?,
            BackendKind::Weighted => *out = self.weighted.solve(p, &self.weighted_options)?,
            BackendKind::Nsb => *out = solve_nsb(p, &self.nsb_options)?,
        }
        out.fallbacks = self.fallbacks;
        if self.x_prev.len() != p.n {
            self.x_prev.resize(p.n, 0.0);
        }
        self.x_prev.copy_from_slice(out.x.as_slice());
        Ok(())
    }
}
