//! The native backend: the shared hierarchical driver with the dense
//! active-set kernel, warm-started from the previous cycle's working sets.
//! No allocation per solve once the workspace has seen the problem's sizes.

use crate::active_set::QpWork;
use crate::hierarchy::{Guess, GuessInfo, Hierarchy, Tag};
use crate::{BackendKind, Error, Options, Problem, Solution, Status};

/// The previous cycle's working set of every level, by meaning (which
/// bound, which row), so it survives changes of the row order.
#[derive(Debug, Default, Clone)]
pub(crate) struct WarmStart {
    sets: Vec<Vec<Tag>>,
    cap: usize,
}

impl WarmStart {
    /// Room for the working sets of `levels` levels (the problem's and the
    /// regularising one) of up to `cap` entries each, reserved before the
    /// first solve: a level first reached in a later cycle (the ones above
    /// had left it nothing to do until then) does not allocate then.
    fn prepare(&mut self, levels: usize, cap: usize) {
        self.cap = cap;
        while self.sets.len() < levels {
            self.sets.push(Vec::with_capacity(cap));
        }
        for s in &mut self.sets {
            if s.capacity() < cap {
                s.reserve(cap);
            }
        }
    }
}

impl Guess for WarmStart {
    fn guess(&mut self, level: usize, qp: &mut QpWork, tags: &[Tag]) -> GuessInfo {
        if let Some(set) = self.sets.get(level) {
            for t in set {
                if qp.working_set.len() >= qp.n_vars {
                    break;
                }
                if let Some(i) = tags.iter().position(|x| x == t) {
                    qp.working_set.push(i);
                }
            }
        }
        GuessInfo::default()
    }

    fn shortcuts(&self) -> bool {
        true
    }

    fn expects_free(&self, level: usize) -> bool {
        self.sets.get(level).is_none_or(|s| s.is_empty())
    }

    fn remember(&mut self, level: usize, qp: &QpWork, tags: &[Tag]) {
        while self.sets.len() <= level {
            self.sets.push(Vec::new());
        }
        let s = &mut self.sets[level];
        s.clear();
        if s.capacity() < self.cap {
            s.reserve(self.cap);
        }
        s.extend(qp.working_set.iter().map(|&i| tags[i]));
    }
}

/// Dense hierarchical active-set HQP.
#[derive(Debug, Default, Clone)]
pub struct NativeHqp {
    hier: Hierarchy,
    warm: WarmStart,
}

impl NativeHqp {
    /// A solver with an empty workspace (it grows on the first solve).
    pub fn new() -> Self {
        Self::default()
    }

    /// Forgets the warm start.
    pub fn reset(&mut self) {
        for s in &mut self.warm.sets {
            s.clear();
        }
    }

    /// Solves `p` into `out`; returns the status (a failed level means the
    /// caller should fall back, see [`crate::Solver`]).
    pub fn solve_into(
        &mut self,
        p: &Problem,
        opts: &Options,
        x_prev: Option<&[f64]>,
        out: &mut Solution,
    ) -> Result<Status, Error> {
        p.validate()?;
        self.warm
            .prepare(p.levels.len() + 1, Hierarchy::max_unknowns(p));
        let st = self.hier.solve(p, opts, x_prev, &mut self.warm, out);
        out.backend = BackendKind::Native;
        Ok(st)
    }
}
