//! The front end: one solver object per control loop, backend selectable.

use nalgebra::DVector;

use crate::{
    BackendKind, ClarabelHqp, Error, NsbOptions, Options, Problem, Solution, WeightedOptions,
    WeightedQp, solve_nsb,
};

/// A reusable solver. Keep one per control loop: it holds the backends'
/// workspaces, the previous answer (for warm start and
/// [`crate::Regularization::TowardPrevious`]) and the fallback counter.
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
    clarabel: ClarabelHqp,
    weighted: WeightedQp,
    x_prev: Option<DVector<f64>>,
    fallbacks: u64,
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
            clarabel: ClarabelHqp::new(),
            weighted: WeightedQp::new(),
            x_prev: None,
            fallbacks: 0,
        }
    }

    /// How many solves fell back from the native backend to clarabel.
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// Forgets the previous answer (warm start and regularisation reference).
    pub fn reset(&mut self) {
        self.x_prev = None;
    }

    /// Solves `p` with the selected backend.
    pub fn solve(&mut self, p: &Problem) -> Result<Solution, Error> {
        let mut sol = match self.backend {
            BackendKind::Clarabel | BackendKind::Native => {
                self.clarabel
                    .solve(p, &self.options, self.x_prev.as_ref())?
            }
            BackendKind::Weighted => self.weighted.solve(p, &self.weighted_options)?,
            BackendKind::Nsb => solve_nsb(p, &self.nsb_options)?,
        };
        sol.fallbacks = self.fallbacks;
        self.x_prev = Some(sol.x.clone());
        Ok(sol)
    }
}
