//! The numbers and plots of a SITL run, computed from its recording.
//!
//! - [`report`]: `report.json`, the run's numbers (timing, bounds, tracking,
//!   latency), and the verdict inputs of `uam sitl --expect`.
//! - [`faults`]: what injected faults did (detection, hold, recovery,
//!   unsafe commands) and the campaign table over many runs.
//! - [`plots`]: PNG plots after the paper's Figs. 4–8.
//! - [`outputs`]: writes a run folder's derived files, the same code at the
//!   end of `uam sitl` and in `uam report`.
//! - [`run_folder`]: reads a run folder back and regenerates its files.

pub mod faults;
pub mod outputs;
pub mod plots;
pub mod report;
pub mod run_folder;
