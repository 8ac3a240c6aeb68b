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

/// The JSON Schema trait every recorded message type implements (with the
/// `schema` feature of `uam-msgs`).
pub use schemars::JsonSchema;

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
    /// How the run ended (in `run.json` as text: `completed`,
    /// `interrupted`, or the process that died and how).
    pub ended: Ended,
    /// The faults injected (`uam sitl --fault`), in the order of their sim
    /// times, each with the sim time it was applied.
    #[serde(default)]
    pub faults: Vec<Injection>,
    /// How often the launcher restarted each service (`uam-planner`), as
    /// its unit's `Restart=` policy says; services never restarted are left out.
    #[serde(default)]
    pub restarts: std::collections::BTreeMap<String, u32>,
    /// Every restart, in order: why, and how long the service was down.
    #[serde(default)]
    pub restart_log: Vec<RestartRecord>,
    /// CPU use of the run's processes over its steady window (`None`
    /// when the run ended before the window).
    #[serde(default)]
    pub cpu: Option<CpuUse>,
}

/// CPU use of a run's processes: user + system time from
/// `/proc/<pid>/stat` over a window of wall time, in % of one core.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CpuUse {
    /// Wall seconds of the window.
    pub window_s: f64,
    /// Per process (`uam-planner`, `uam-simulator`, `uam-sitl` for the
    /// launcher and its recorder).
    pub percent: std::collections::BTreeMap<String, f64>,
    /// The stack: every service, without the simulator and the launcher.
    pub stack_percent: f64,
    /// Every process of the run.
    pub all_percent: f64,
    /// Processes that were restarted within the window: theirs counts
    /// from their last start.
    #[serde(default)]
    pub restarted: Vec<String>,
    /// Each process's scheduling at its last reading (`SCHED_OTHER`,
    /// `SCHED_FIFO 10`: `runtime.rt_priority`).
    #[serde(default)]
    pub scheduler: std::collections::BTreeMap<String, String>,
}

/// One restart of a service by the launcher.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RestartRecord {
    /// The service (`uam-planner`).
    pub service: String,
    /// How its previous process ended (`was killed by signal SIGKILL`).
    pub why: String,
    /// Sim time its end was seen, s.
    pub ended_at_s: f64,
    /// Sim time the new process reported READY=1, s (`None`: never).
    pub ready_at_s: Option<f64>,
    /// Wall time from the end seen to READY=1, s (`None`: never).
    pub down_wall_s: Option<f64>,
}

/// A fault of the run and when it was applied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Injection {
    /// The fault as given (`kill:planner@14`).
    pub spec: uam_faults::FaultSpec,
    /// Sim time it was applied, s (`None`: the run ended before).
    pub injected_at_s: Option<f64>,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "String", from = "String")]
pub enum Ended {
    /// The simulator played the scenario to its end. `on_stop` names the
    /// processes that did not stop cleanly afterwards (empty when all did).
    Completed {
        /// Processes that failed to stop cleanly, with what happened.
        on_stop: Vec<String>,
    },
    /// Stopped by SIGINT or SIGTERM before the end.
    Interrupted,
    /// A process of the stack died (or stopped pinging its watchdog).
    ChildDied {
        /// The process.
        name: String,
        /// What happened ("exited with status 1", ...).
        what: String,
    },
}

impl Ended {
    /// A completed run whose processes all stopped cleanly.
    pub const COMPLETED: Ended = Ended::Completed {
        on_stop: Vec::new(),
    };

    /// True when the scenario was played to its end.
    pub fn completed(&self) -> bool {
        matches!(self, Ended::Completed { .. })
    }
}

const ON_STOP: &str = "completed; on stop: ";

impl std::fmt::Display for Ended {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Ended::Completed { on_stop } if on_stop.is_empty() => f.write_str("completed"),
            Ended::Completed { on_stop } => write!(f, "{ON_STOP}{}", on_stop.join(", ")),
            Ended::Interrupted => f.write_str("interrupted"),
            Ended::ChildDied { name, what } => write!(f, "{name} {what}"),
        }
    }
}

impl From<Ended> for String {
    fn from(e: Ended) -> String {
        e.to_string()
    }
}

impl From<String> for Ended {
    /// Reads the text of `run.json` back ([`Ended`]'s `Display`).
    fn from(s: String) -> Ended {
        if s == "completed" {
            Ended::COMPLETED
        } else if let Some(rest) = s.strip_prefix(ON_STOP) {
            Ended::Completed {
                on_stop: rest.split(", ").map(str::to_string).collect(),
            }
        } else if s == "interrupted" {
            Ended::Interrupted
        } else {
            let (name, what) = s.split_once(' ').unwrap_or((s.as_str(), ""));
            Ended::ChildDied {
                name: name.to_string(),
                what: what.to_string(),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_ending_reads_back_from_its_text() {
        let all = [
            Ended::COMPLETED,
            Ended::Completed {
                on_stop: vec!["uam-planner killed".into(), "uam-estimator exited 1".into()],
            },
            Ended::Interrupted,
            Ended::ChildDied {
                name: "uam-planner".into(),
                what: "exited with status 1".into(),
            },
        ];
        for e in all {
            let json = serde_json::to_string(&e).unwrap();
            assert!(json.starts_with('"'), "{json}");
            assert_eq!(serde_json::from_str::<Ended>(&json).unwrap(), e);
        }
        assert_eq!(Ended::COMPLETED.to_string(), "completed");
        assert!(!Ended::Interrupted.completed());
    }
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
