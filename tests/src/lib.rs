//! Multi-process system tests of the UAM flight stack.
//!
//! The tests live in `tests/`; this library holds what they share.

pub mod procs;
