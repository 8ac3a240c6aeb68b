//! Problem data: a box on the variables and a stack of prioritised levels.

use nalgebra::{DMatrix, DVector};

use crate::Error;

/// Optional inequality rows of a level: `lower <= C x <= upper`.
///
/// Use `f64::NEG_INFINITY` / `f64::INFINITY` for absent sides. A row with
/// `lower == upper` is an equality row solved with the same priority.
#[derive(Debug, Clone, PartialEq)]
pub struct Inequality {
    /// Row matrix `C` (rows × n).
    pub c: DMatrix<f64>,
    /// Lower bounds on `C x`.
    pub lower: DVector<f64>,
    /// Upper bounds on `C x`.
    pub upper: DVector<f64>,
}

/// One priority level: minimise `‖A x − b‖²` plus the squared violation of
/// the optional inequality rows, without degrading any higher level.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// Task matrix `A` (rows × n). May have zero rows.
    pub a: DMatrix<f64>,
    /// Task target `b`.
    pub b: DVector<f64>,
    /// Optional inequality rows of this level.
    pub ineq: Option<Inequality>,
}

impl Level {
    /// A least-squares level `‖A x − b‖²` without inequality rows.
    pub fn new(a: DMatrix<f64>, b: DVector<f64>) -> Self {
        Self { a, b, ineq: None }
    }

    /// Adds inequality rows `lower <= C x <= upper` to the level.
    pub fn with_inequality(
        mut self,
        c: DMatrix<f64>,
        lower: DVector<f64>,
        upper: DVector<f64>,
    ) -> Self {
        self.ineq = Some(Inequality { c, lower, upper });
        self
    }

    /// A level with only inequality rows (no least-squares part).
    pub fn inequality_only(c: DMatrix<f64>, lower: DVector<f64>, upper: DVector<f64>) -> Self {
        let n = c.ncols();
        Self::new(DMatrix::zeros(0, n), DVector::zeros(0)).with_inequality(c, lower, upper)
    }

    /// Number of task (least-squares) rows.
    pub fn task_rows(&self) -> usize {
        self.a.nrows()
    }

    /// Number of inequality rows.
    pub fn ineq_rows(&self) -> usize {
        self.ineq.as_ref().map_or(0, |i| i.c.nrows())
    }
}

/// A hierarchical least-squares problem over `n` variables.
///
/// The box `lower <= x <= upper` is a hard constraint at every level; an
/// entry with `lower == upper` fixes that variable. Levels are in priority
/// order, the first is the most important. The fields are public so that a
/// caller can update the data in place from cycle to cycle; every solve
/// validates the problem again.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Number of variables.
    pub n: usize,
    /// Lower bounds of the box (`-inf` allowed).
    pub lower: DVector<f64>,
    /// Upper bounds of the box (`+inf` allowed).
    pub upper: DVector<f64>,
    /// The levels, highest priority first.
    pub levels: Vec<Level>,
}

impl Problem {
    /// Builds and validates a problem.
    pub fn new(
        n: usize,
        lower: DVector<f64>,
        upper: DVector<f64>,
        levels: Vec<Level>,
    ) -> Result<Self, Error> {
        let p = Self {
            n,
            lower,
            upper,
            levels,
        };
        p.validate()?;
        Ok(p)
    }

    /// A problem with an unbounded box and no levels yet.
    pub fn unbounded(n: usize) -> Self {
        Self {
            n,
            lower: DVector::from_element(n, f64::NEG_INFINITY),
            upper: DVector::from_element(n, f64::INFINITY),
            levels: Vec::new(),
        }
    }

    /// Checks dimensions, finiteness and bound order; names the first fault.
    /// Does not allocate unless it reports an error.
    pub fn validate(&self) -> Result<(), Error> {
        if self.n == 0 {
            return Err(Error::Empty);
        }
        check_len(None, "box lower", self.n, self.lower.len())?;
        check_len(None, "box upper", self.n, self.upper.len())?;
        check_bounds(None, "box", self.lower.as_slice(), self.upper.as_slice())?;
        for (k, level) in self.levels.iter().enumerate() {
            let k = Some(k + 1);
            check_len(k, "A columns", self.n, level.a.ncols())?;
            check_len(k, "b (rows of A)", level.a.nrows(), level.b.len())?;
            check_matrix(k, "A", &level.a)?;
            check_vector(k, "b", level.b.as_slice())?;
            if let Some(ineq) = &level.ineq {
                let m = ineq.c.nrows();
                check_len(k, "C columns", self.n, ineq.c.ncols())?;
                check_len(k, "c_lower (rows of C)", m, ineq.lower.len())?;
                check_len(k, "c_upper (rows of C)", m, ineq.upper.len())?;
                check_matrix(k, "C", &ineq.c)?;
                check_bounds(
                    k,
                    "inequality",
                    ineq.lower.as_slice(),
                    ineq.upper.as_slice(),
                )?;
            }
        }
        Ok(())
    }

    /// Largest number of task rows over the levels.
    pub fn max_task_rows(&self) -> usize {
        self.levels.iter().map(Level::task_rows).max().unwrap_or(0)
    }

    /// Largest number of inequality rows over the levels.
    pub fn max_ineq_rows(&self) -> usize {
        self.levels.iter().map(Level::ineq_rows).max().unwrap_or(0)
    }

    /// Total number of inequality rows over all levels.
    pub fn total_ineq_rows(&self) -> usize {
        self.levels.iter().map(Level::ineq_rows).sum()
    }
}

fn name(level: Option<usize>, what: &str) -> String {
    match level {
        Some(k) => format!("level {k} {what}"),
        None => what.to_string(),
    }
}

fn check_len(level: Option<usize>, what: &str, expected: usize, got: usize) -> Result<(), Error> {
    if expected == got {
        Ok(())
    } else {
        Err(Error::Dimension {
            what: name(level, what),
            expected,
            got,
        })
    }
}

fn check_matrix(level: Option<usize>, what: &str, m: &DMatrix<f64>) -> Result<(), Error> {
    // Fast path: one pass over the storage (finite entries have a finite sum
    // of absolute values, barring overflow, which the slow path sorts out).
    if m.as_slice()
        .iter()
        .fold(0.0_f64, |a, v| a + v.abs())
        .is_finite()
    {
        return Ok(());
    }
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            let v = m[(i, j)];
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    what: name(level, what),
                    index: format!("({i}, {j})"),
                    value: v,
                });
            }
        }
    }
    Ok(())
}

fn check_vector(level: Option<usize>, what: &str, v: &[f64]) -> Result<(), Error> {
    if v.iter().fold(0.0_f64, |a, x| a + x.abs()).is_finite() {
        return Ok(());
    }
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(Error::NonFinite {
            what: name(level, what),
            index: i.to_string(),
            value: v[i],
        }),
        None => Ok(()),
    }
}

/// Bounds may be infinite on their open side, never NaN, never `lower = +inf`
/// or `upper = -inf`, never inverted.
fn check_bounds(
    level: Option<usize>,
    what: &str,
    lower: &[f64],
    upper: &[f64],
) -> Result<(), Error> {
    for (i, (&l, &u)) in lower.iter().zip(upper).enumerate() {
        if l.is_nan() || l == f64::INFINITY {
            return Err(Error::NonFinite {
                what: name(level, &format!("{what} lower")),
                index: i.to_string(),
                value: l,
            });
        }
        if u.is_nan() || u == f64::NEG_INFINITY {
            return Err(Error::NonFinite {
                what: name(level, &format!("{what} upper")),
                index: i.to_string(),
                value: u,
            });
        }
        if l > u {
            return Err(Error::InvertedBounds {
                what: name(level, what),
                index: i,
                lower: l,
                upper: u,
            });
        }
    }
    Ok(())
}
