//! A plain, JSON-friendly shape of a problem and of a solution.
//!
//! `{"n": 8, "lower": [...], "upper": [...], "levels": [{"A": [[...], ...],
//! "b": [...], "C": [[...]], "c_lower": [...], "c_upper": [...]}]}`, matrices
//! row-major. JSON has no infinities: a `null` bound means "absent" (−∞ for a
//! lower bound, +∞ for an upper one), and infinite bounds serialise as `null`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Deserializer, Serialize};

use crate::{Error, Inequality, Level, Problem, Solution};

/// Serde shape of a [`Problem`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProblemSpec {
    /// Number of variables.
    pub n: usize,
    /// Box lower bounds (`null` = −∞).
    #[serde(deserialize_with = "lower_bounds")]
    pub lower: Vec<f64>,
    /// Box upper bounds (`null` = +∞).
    #[serde(deserialize_with = "upper_bounds")]
    pub upper: Vec<f64>,
    /// Levels, highest priority first.
    pub levels: Vec<LevelSpec>,
}

/// Serde shape of a [`Level`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelSpec {
    /// Task matrix, row-major.
    #[serde(rename = "A", default)]
    pub a: Vec<Vec<f64>>,
    /// Task target.
    #[serde(default)]
    pub b: Vec<f64>,
    /// Inequality rows, row-major.
    #[serde(rename = "C", default, skip_serializing_if = "Option::is_none")]
    pub c: Option<Vec<Vec<f64>>>,
    /// Lower bounds of the inequality rows (`null` entries = −∞; absent = all −∞).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "opt_lower_bounds"
    )]
    pub c_lower: Option<Vec<f64>>,
    /// Upper bounds of the inequality rows (`null` entries = +∞; absent = all +∞).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "opt_upper_bounds"
    )]
    pub c_upper: Option<Vec<f64>>,
}

fn with_default<'de, D: Deserializer<'de>>(d: D, fill: f64) -> Result<Vec<f64>, D::Error> {
    let v: Vec<Option<f64>> = Vec::deserialize(d)?;
    Ok(v.into_iter().map(|x| x.unwrap_or(fill)).collect())
}
fn lower_bounds<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    with_default(d, f64::NEG_INFINITY)
}
fn upper_bounds<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    with_default(d, f64::INFINITY)
}
fn opt_lower_bounds<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    let v: Option<Vec<Option<f64>>> = Option::deserialize(d)?;
    Ok(v.map(|v| {
        v.into_iter()
            .map(|x| x.unwrap_or(f64::NEG_INFINITY))
            .collect()
    }))
}
fn opt_upper_bounds<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    let v: Option<Vec<Option<f64>>> = Option::deserialize(d)?;
    Ok(v.map(|v| v.into_iter().map(|x| x.unwrap_or(f64::INFINITY)).collect()))
}

fn matrix(what: &str, rows: &[Vec<f64>], n: usize) -> Result<DMatrix<f64>, Error> {
    for (i, r) in rows.iter().enumerate() {
        if r.len() != n {
            return Err(Error::Dimension {
                what: format!("{what} row {i} length"),
                expected: n,
                got: r.len(),
            });
        }
    }
    Ok(DMatrix::from_fn(rows.len(), n, |i, j| rows[i][j]))
}

impl TryFrom<&ProblemSpec> for Problem {
    type Error = Error;
    fn try_from(s: &ProblemSpec) -> Result<Self, Error> {
        let mut levels = Vec::with_capacity(s.levels.len());
        for (k, l) in s.levels.iter().enumerate() {
            let name = format!("level {}", k + 1);
            let a = matrix(&format!("{name} A"), &l.a, s.n)?;
            let ineq = match &l.c {
                None => {
                    if l.c_lower.is_some() || l.c_upper.is_some() {
                        return Err(Error::Dimension {
                            what: format!("{name} C (c_lower/c_upper given without C) rows"),
                            expected: 1,
                            got: 0,
                        });
                    }
                    None
                }
                Some(c) => {
                    let m = c.len();
                    let c = matrix(&format!("{name} C"), c, s.n)?;
                    let lower = l
                        .c_lower
                        .clone()
                        .unwrap_or_else(|| vec![f64::NEG_INFINITY; m]);
                    let upper = l.c_upper.clone().unwrap_or_else(|| vec![f64::INFINITY; m]);
                    Some(Inequality {
                        c,
                        lower: DVector::from_vec(lower),
                        upper: DVector::from_vec(upper),
                    })
                }
            };
            levels.push(Level {
                a,
                b: DVector::from_vec(l.b.clone()),
                ineq,
            });
        }
        Problem::new(
            s.n,
            DVector::from_vec(s.lower.clone()),
            DVector::from_vec(s.upper.clone()),
            levels,
        )
    }
}

impl TryFrom<ProblemSpec> for Problem {
    type Error = Error;
    fn try_from(s: ProblemSpec) -> Result<Self, Error> {
        Problem::try_from(&s)
    }
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

impl From<&Problem> for ProblemSpec {
    fn from(p: &Problem) -> Self {
        Self {
            n: p.n,
            lower: p.lower.iter().copied().collect(),
            upper: p.upper.iter().copied().collect(),
            levels: p
                .levels
                .iter()
                .map(|l| LevelSpec {
                    a: rows(&l.a),
                    b: l.b.iter().copied().collect(),
                    c: l.ineq.as_ref().map(|i| rows(&i.c)),
                    c_lower: l.ineq.as_ref().map(|i| i.lower.iter().copied().collect()),
                    c_upper: l.ineq.as_ref().map(|i| i.upper.iter().copied().collect()),
                })
                .collect(),
        }
    }
}

/// Serde shape of one level's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelReportSpec {
    /// `sqrt(‖A x − b‖² + ‖violation of C rows‖²)` at the final `x`.
    pub residual_norm: f64,
    /// Indices of variables at a box bound after this level was solved.
    pub active_bounds: Vec<usize>,
    /// Status of this level.
    pub status: String,
    /// Iterations spent on this level.
    pub iterations: u32,
}

/// Serde shape of a [`Solution`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolutionSpec {
    /// `"solved"` or the failure.
    pub status: String,
    /// The solution.
    pub x: Vec<f64>,
    /// One entry per user level (the regularising level is not listed).
    pub levels: Vec<LevelReportSpec>,
    /// Indices of variables at a box bound in the final `x`.
    pub active_bounds: Vec<usize>,
    /// Wall time of the solve in microseconds.
    pub solve_time_us: f64,
    /// Which backend produced `x`.
    pub backend: String,
    /// How many solves of this solver fell back to clarabel so far.
    pub fallbacks: u64,
}

impl From<&Solution> for SolutionSpec {
    fn from(s: &Solution) -> Self {
        Self {
            status: s.status.as_str().to_string(),
            x: s.x.iter().copied().collect(),
            levels: s
                .levels
                .iter()
                .map(|l| LevelReportSpec {
                    residual_norm: l.residual_norm,
                    active_bounds: l.active_bounds.clone(),
                    status: l.status.as_str().to_string(),
                    iterations: l.iterations,
                })
                .collect(),
            active_bounds: s.active_bounds.clone(),
            solve_time_us: s.solve_time.as_secs_f64() * 1e6,
            backend: s.backend.as_str().to_string(),
            fallbacks: s.fallbacks,
        }
    }
}
