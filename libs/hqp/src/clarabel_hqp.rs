//! Strict-priority HQP over clarabel: every level QP goes through clarabel's
//! interior-point method; its active set is then finished exactly by the
//! active-set kernel and checked against the interior-point objective.
//! The level structure (null spaces, carried rows, fixed bounds) is the
//! shared driver of [`crate::hierarchy`].

use nalgebra::DVector;

use crate::hierarchy::Hierarchy;
use crate::lsqp::IpmGuess;
use crate::{BackendKind, Error, Options, Problem, Solution};

/// Strict-priority HQP through clarabel. Keeps one clarabel solver per
/// level and reuses it (`update_*`) while the level's shape is unchanged.
#[derive(Default)]
pub struct ClarabelHqp {
    hier: Hierarchy,
    ipm: IpmGuess,
}

impl std::fmt::Debug for ClarabelHqp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelHqp").finish_non_exhaustive()
    }
}

impl ClarabelHqp {
    /// A solver with an empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Solves `p` by strict priority. `x_prev` is the reference of
    /// [`crate::Regularization::TowardPrevious`] (ignored otherwise).
    pub fn solve(
        &mut self,
        p: &Problem,
        opts: &Options,
        x_prev: Option<&DVector<f64>>,
    ) -> Result<Solution, Error> {
        let mut out = Solution::default();
        self.solve_into(p, opts, x_prev.map(|v| v.as_slice()), &mut out)?;
        Ok(out)
    }

    /// As [`Self::solve`], into an existing solution.
    pub fn solve_into(
        &mut self,
        p: &Problem,
        opts: &Options,
        x_prev: Option<&[f64]>,
        out: &mut Solution,
    ) -> Result<(), Error> {
        p.validate()?;
        self.ipm.failures = 0;
        // The interior point seeds the active set; its finishing iterations
        // get a generous cap of their own (this backend is the fallback).
        let opts = Options {
            max_iter: opts.max_iter.max(500),
            ..opts.clone()
        };
        self.hier.solve(p, &opts, x_prev, &mut self.ipm, out);
        out.backend = BackendKind::Clarabel;
        Ok(())
    }
}
