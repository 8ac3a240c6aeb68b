//! The error type of the crate.

use thiserror::Error;

/// Everything that can go wrong when building or solving a problem.
///
/// Bad input is always reported through this type; nothing in the crate
/// panics on a malformed problem.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// A matrix or vector has the wrong size.
    #[error("dimension mismatch in {what}: expected {expected}, got {got}")]
    Dimension {
        /// Which object is wrong, e.g. `level 2 A columns`.
        what: String,
        /// The size that was expected.
        expected: usize,
        /// The size that was found.
        got: usize,
    },
    /// A NaN (or an infinity where only finite values make sense).
    #[error("non-finite value {value} in {what} at {index}")]
    NonFinite {
        /// Which object holds the value, e.g. `level 1 b`.
        what: String,
        /// Position of the value: `i` for vectors, `(i, j)` for matrices.
        index: String,
        /// The value itself.
        value: f64,
    },
    /// A lower bound above its upper bound.
    #[error("{what}: lower bound {lower} > upper bound {upper} at index {index}")]
    InvertedBounds {
        /// Which pair of bounds, e.g. `box` or `level 3 inequality`.
        what: String,
        /// Index of the offending entry.
        index: usize,
        /// The lower bound.
        lower: f64,
        /// The upper bound.
        upper: f64,
    },
    /// The problem has no variables.
    #[error("the problem has no variables (n = 0)")]
    Empty,
    /// A problem is larger than the workspace a solver was built for.
    #[error("problem exceeds the solver capacity: {what} {got} > {capacity}")]
    Capacity {
        /// Which size is too large.
        what: &'static str,
        /// The size that was requested.
        got: usize,
        /// The size the solver was built for.
        capacity: usize,
    },
    /// The underlying QP engine could not be set up.
    #[error("QP engine setup failed: {0}")]
    Engine(String),
}
