//! Recordings of the UAM flight stack: the messages of a run in memory
//! ([`recording`]), their MCAP file ([`mcap`]), hop traces and their Chrome
//! trace events ([`hops`]), and the run folder that holds them.
//!
//! A run folder (written by `uam sitl`) holds:
//!
//! | file | what |
//! |---|---|
//! | `run.json` | [`RunInfo`]: mode, speed, IPC prefix, how the run ended |
//! | `airframe.toml`, `scenario.toml` | the effective configuration (overrides applied) |
//! | `recording.mcap` | every topic, one channel each, JSON messages with a JSON Schema per channel |
//! | `hops.jsonl` | every `trace/hops` message, one JSON object per line |
//! | `report.json` | the run's numbers (see [`report`]) |
//! | `trace.json` | Chrome trace events of the hops (opens in Perfetto) |
//! | `plots/*.png` | the paper's Figs. 4–8 |

pub mod hops;
pub mod mcap;
pub mod recording;
pub mod synthetic;

use serde::{Deserialize, Serialize};

/// What a run folder's `run.json` says about the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// Planner mode (`paper`, `hard-limits`, `weighted`, `nsb`).
    pub mode: String,
    /// Sim seconds per wall second.
    pub speed: f64,
    /// IPC prefix of the run's stack.
    pub ipc_prefix: String,
    /// Wall-clock start, seconds since the Unix epoch.
    pub started_unix_s: f64,
    /// Sim time reached, s.
    pub sim_time_s: f64,
    /// How the run ended: `completed`, `interrupted`, or the child that died.
    pub ended: String,
}

/// File names inside a run folder.
pub mod files {
    /// Run information.
    pub const RUN: &str = "run.json";
    /// Effective airframe.
    pub const AIRFRAME: &str = "airframe.toml";
    /// Effective scenario.
    pub const SCENARIO: &str = "scenario.toml";
    /// The MCAP recording.
    pub const RECORDING: &str = "recording.mcap";
    /// Hop traces, JSON lines.
    pub const HOPS: &str = "hops.jsonl";
    /// The report.
    pub const REPORT: &str = "report.json";
    /// Chrome trace events.
    pub const TRACE: &str = "trace.json";
    /// Plots folder.
    pub const PLOTS: &str = "plots";
}
