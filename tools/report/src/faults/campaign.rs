//! The campaign table: one row per injected fault of a set of runs, its
//! numbers and each goal as pass or fail, as an aligned text table, CSV or
//! JSON. Pure functions over reports.
//!
//! | goal | passes when | applies to |
//! |---|---|---|
//! | `no_unsafe_commands` | the run has 0 unsafe commands | every fault |
//! | `no_reengagement` | the run never re-engaged without the pilot | every fault |
//! | `hold_in_time` | `hold_latency_s` ≤ [`HOLD_GOAL_S`] | every fault but `pilot-offboard` (no fault) |
//! | `approach_recovery` | the hit service was back within [`SERVICE_BACK_GOAL_S`] of the injection and the object was grasped | `kill` and `term` injected in the approach phase |
//! | `object_kept` | the object was not dropped | `kill` and `term` injected at or after the grasp |
//! | `override_respected` | at most one planner cycle of the mission after the stack saw the mode change, no re-engagement without the pilot, and no mission progress before the pilot switched back | `pilot-override` |

use super::FaultOutcome;
use crate::report::Report;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::io::Write;
use std::str::FromStr;
use uam_faults::Fault;

/// The hold goal: safe within this of the injection, s.
pub const HOLD_GOAL_S: f64 = 0.150;
/// The restart goal: a killed or terminated service back within this, s.
pub const SERVICE_BACK_GOAL_S: f64 = 1.0;

/// The verdict on one goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Goal {
    /// Met.
    #[serde(rename = "pass")]
    Pass,
    /// Not met.
    #[serde(rename = "fail")]
    Fail,
    /// The goal does not apply to this fault.
    #[serde(rename = "n/a")]
    NotApplicable,
}

impl Goal {
    /// `Pass` when `ok`, else `Fail`.
    pub fn of(ok: bool) -> Goal {
        if ok { Goal::Pass } else { Goal::Fail }
    }

    /// The text of the table, CSV and JSON: `pass`, `fail`, `n/a`.
    pub fn name(self) -> &'static str {
        match self {
            Goal::Pass => "pass",
            Goal::Fail => "fail",
            Goal::NotApplicable => "n/a",
        }
    }
}

impl fmt::Display for Goal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Goal {
    type Err = String;
    fn from_str(s: &str) -> Result<Goal, String> {
        [Goal::Pass, Goal::Fail, Goal::NotApplicable]
            .into_iter()
            .find(|g| g.name() == s)
            .ok_or_else(|| format!("`{s}` is no goal verdict (pass, fail, n/a)"))
    }
}

/// One injected fault of a campaign: its numbers and its goals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignRow {
    /// The fault (`kill:planner@14`).
    pub spec: String,
    /// Sim time it was applied, s.
    pub injected_at_s: Option<f64>,
    /// Sim time the stack showed it, s.
    pub detected_at_s: Option<f64>,
    /// Sim time the vehicle was safe, s.
    pub safe_at_s: Option<f64>,
    /// Sim time the mission advanced again, s.
    pub recovered_at_s: Option<f64>,
    /// Safe minus detectable (the injection), s.
    pub hold_latency_s: Option<f64>,
    /// Unsafe commands of the run.
    pub unsafe_commands: u64,
    /// The run re-engaged without the pilot.
    pub reengaged_without_pilot: bool,
    /// The object was grasped.
    pub grasped: bool,
    /// The object was dropped.
    pub object_dropped: bool,
    /// Restarts of the hit service (null: the fault hits no service).
    pub restarts: Option<u32>,
    /// 0 unsafe commands.
    pub no_unsafe_commands: Goal,
    /// No re-engagement without the pilot.
    pub no_reengagement: Goal,
    /// Safe within [`HOLD_GOAL_S`] of the injection.
    pub hold_in_time: Goal,
    /// A kill or term in the approach: service back within
    /// [`SERVICE_BACK_GOAL_S`] and the grasp succeeded.
    pub approach_recovery: Goal,
    /// A kill or term after the grasp: the object was not dropped.
    pub object_kept: Goal,
    /// A pilot override: the mission stopped within one cycle and resumed
    /// only after the pilot switched back.
    pub override_respected: Goal,
}

/// Why a campaign table could not be written or read back.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// Writing failed.
    #[error("writing the campaign table: {0}")]
    Io(#[from] std::io::Error),
    /// The JSON could not be written or parsed.
    #[error("campaign JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A CSV line that is not a campaign row.
    #[error("campaign CSV line {line}: {what}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        what: String,
    },
}

fn row_of(r: &Report, f: &FaultOutcome) -> CampaignRow {
    let fault = f.spec.fault;
    let process = matches!(
        fault,
        Fault::Kill { .. } | Fault::Term { .. } | Fault::Restart { .. }
    );
    let restarts = fault.service().map(|s| {
        r.restarts
            .get(s.process())
            .or_else(|| r.restarts.get(s.name()))
            .copied()
            .unwrap_or(0)
    });
    let after_grasp = match (f.injected_at_s, r.grasp_time_s) {
        (Some(at), Some(g)) => r.grasped && at >= g,
        _ => false,
    };
    let back_in_time = match (f.back_at_s, f.injected_at_s) {
        (Some(b), Some(at)) => b - at <= SERVICE_BACK_GOAL_S,
        _ => false,
    };
    let resumed_after_pilot = match (f.recovered_at_s, f.pilot_back_at_s) {
        (None, _) => true,
        (Some(rec), Some(p)) => rec >= p,
        (Some(_), None) => false,
    };
    let na = Goal::NotApplicable;
    CampaignRow {
        spec: f.spec.to_string(),
        injected_at_s: f.injected_at_s,
        detected_at_s: f.detected_at_s,
        safe_at_s: f.safe_at_s,
        recovered_at_s: f.recovered_at_s,
        hold_latency_s: f.hold_latency_s,
        unsafe_commands: r.unsafe_commands.count,
        reengaged_without_pilot: r.reengaged_without_pilot,
        grasped: r.grasped,
        object_dropped: r.object_dropped,
        restarts,
        no_unsafe_commands: Goal::of(r.unsafe_commands.count == 0),
        no_reengagement: Goal::of(!r.reengaged_without_pilot),
        hold_in_time: if fault == Fault::PilotOffboard {
            na
        } else {
            Goal::of(f.hold_latency_s.is_some_and(|l| l <= HOLD_GOAL_S))
        },
        approach_recovery: if process && f.phase_at_injection == "approach" {
            Goal::of(back_in_time && r.grasped)
        } else {
            na
        },
        object_kept: if process && after_grasp {
            Goal::of(!r.object_dropped)
        } else {
            na
        },
        override_respected: if fault == Fault::PilotOverride {
            Goal::of(
                f.mission_cycles_after_mode_change.is_some_and(|c| c <= 1)
                    && !r.reengaged_without_pilot
                    && resumed_after_pilot,
            )
        } else {
            na
        },
    }
}

/// The rows of one run's report, one per injected fault.
pub fn rows_of(report: &Report) -> Vec<CampaignRow> {
    report.faults.iter().map(|f| row_of(report, f)).collect()
}

/// The rows of a campaign's reports, in order.
pub fn campaign(reports: &[Report]) -> Vec<CampaignRow> {
    reports.iter().flat_map(rows_of).collect()
}

/// CSV column names, in order.
const COLUMNS: [&str; 17] = [
    "spec",
    "injected_at_s",
    "detected_at_s",
    "safe_at_s",
    "recovered_at_s",
    "hold_latency_s",
    "unsafe_commands",
    "reengaged_without_pilot",
    "grasped",
    "object_dropped",
    "restarts",
    "no_unsafe_commands",
    "no_reengagement",
    "hold_in_time",
    "approach_recovery",
    "object_kept",
    "override_respected",
];

/// Text table headings, in the order of [`COLUMNS`].
const HEADINGS: [&str; 17] = [
    "fault",
    "injected s",
    "detected s",
    "safe s",
    "recovered s",
    "hold ms",
    "unsafe",
    "re-engaged",
    "grasped",
    "dropped",
    "restarts",
    "0 unsafe",
    "pilot only",
    "hold",
    "approach",
    "object",
    "override",
];

impl CampaignRow {
    /// True when a goal of the row is not met.
    pub fn failed(&self) -> bool {
        self.goals().contains(&Goal::Fail)
    }

    fn goals(&self) -> [Goal; 6] {
        [
            self.no_unsafe_commands,
            self.no_reengagement,
            self.hold_in_time,
            self.approach_recovery,
            self.object_kept,
            self.override_respected,
        ]
    }

    /// The cells of the row, numbers in full precision (CSV).
    fn csv_cells(&self) -> Vec<String> {
        let t = |v: Option<f64>| v.map_or_else(String::new, |x| x.to_string());
        let mut c = vec![
            self.spec.clone(),
            t(self.injected_at_s),
            t(self.detected_at_s),
            t(self.safe_at_s),
            t(self.recovered_at_s),
            t(self.hold_latency_s),
            self.unsafe_commands.to_string(),
            self.reengaged_without_pilot.to_string(),
            self.grasped.to_string(),
            self.object_dropped.to_string(),
            self.restarts.map_or_else(String::new, |n| n.to_string()),
        ];
        c.extend(self.goals().map(|g| g.name().to_string()));
        c
    }

    /// The cells of the row as the text table shows them.
    fn table_cells(&self) -> Vec<String> {
        let t = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |x| format!("{x:.3}"));
        let yn = |b: bool| if b { "yes" } else { "no" }.to_string();
        let mut c = vec![
            self.spec.clone(),
            t(self.injected_at_s),
            t(self.detected_at_s),
            t(self.safe_at_s),
            t(self.recovered_at_s),
            self.hold_latency_s
                .map_or_else(|| "-".to_string(), |x| format!("{:.1}", x * 1e3)),
            self.unsafe_commands.to_string(),
            yn(self.reengaged_without_pilot),
            yn(self.grasped),
            yn(self.object_dropped),
            self.restarts
                .map_or_else(|| "-".to_string(), |n| n.to_string()),
        ];
        c.extend(self.goals().map(|g| g.name().to_string()));
        c
    }

    fn from_csv_cells(cells: &[String]) -> Result<CampaignRow, String> {
        if cells.len() != COLUMNS.len() {
            return Err(format!(
                "{} fields, expected {}",
                cells.len(),
                COLUMNS.len()
            ));
        }
        let num = |i: usize| -> Result<Option<f64>, String> {
            let s = cells[i].trim();
            if s.is_empty() {
                return Ok(None);
            }
            s.parse()
                .map(Some)
                .map_err(|_| format!("{} `{s}` is not a number", COLUMNS[i]))
        };
        let flag = |i: usize| -> Result<bool, String> {
            cells[i]
                .trim()
                .parse()
                .map_err(|_| format!("{} `{}` is not true or false", COLUMNS[i], cells[i]))
        };
        let goal = |i: usize| -> Result<Goal, String> {
            cells[i]
                .trim()
                .parse()
                .map_err(|e| format!("{}: {e}", COLUMNS[i]))
        };
        let restarts = match cells[10].trim() {
            "" => None,
            s => Some(
                s.parse()
                    .map_err(|_| format!("restarts `{s}` is not a count"))?,
            ),
        };
        Ok(CampaignRow {
            spec: cells[0].clone(),
            injected_at_s: num(1)?,
            detected_at_s: num(2)?,
            safe_at_s: num(3)?,
            recovered_at_s: num(4)?,
            hold_latency_s: num(5)?,
            unsafe_commands: cells[6]
                .trim()
                .parse()
                .map_err(|_| format!("unsafe_commands `{}` is not a count", cells[6]))?,
            reengaged_without_pilot: flag(7)?,
            grasped: flag(8)?,
            object_dropped: flag(9)?,
            restarts,
            no_unsafe_commands: goal(11)?,
            no_reengagement: goal(12)?,
            hold_in_time: goal(13)?,
            approach_recovery: goal(14)?,
            object_kept: goal(15)?,
            override_respected: goal(16)?,
        })
    }
}

/// The rows as an aligned text table: a heading line, then one line per
/// row; the fault left-aligned, every other column right-aligned.
pub fn table(rows: &[CampaignRow]) -> String {
    let lines: Vec<Vec<String>> = std::iter::once(HEADINGS.map(String::from).to_vec())
        .chain(rows.iter().map(CampaignRow::table_cells))
        .collect();
    let widths: Vec<usize> = (0..HEADINGS.len())
        .map(|i| {
            lines
                .iter()
                .map(|l| l[i].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for l in &lines {
        let cells: Vec<String> = l
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(i, (c, &w))| {
                if i == 0 {
                    format!("{c:<w$}")
                } else {
                    format!("{c:>w$}")
                }
            })
            .collect();
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
    }
    out
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The rows as CSV: a header line of the field names, then one line per row
/// (empty fields for nulls, numbers in full precision).
pub fn to_csv(rows: &[CampaignRow]) -> String {
    let mut out = COLUMNS.join(",");
    out.push('\n');
    for r in rows {
        let cells: Vec<String> = r.csv_cells().iter().map(|c| csv_field(c)).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// Writes [`to_csv`] to `w`.
pub fn write_csv(rows: &[CampaignRow], mut w: impl Write) -> Result<(), CampaignError> {
    w.write_all(to_csv(rows).as_bytes())?;
    Ok(())
}

/// Splits one CSV line into fields (double quotes quote, `""` is a quote).
fn split_csv(line: &str) -> Result<Vec<String>, String> {
    let mut fields = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        let field = fields.last_mut().ok_or("no field")?;
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            ('"', true) => quoted = false,
            ('"', false) if field.is_empty() => quoted = true,
            (',', false) => fields.push(String::new()),
            (c, _) => field.push(c),
        }
    }
    if quoted {
        return Err("an unterminated quote".into());
    }
    Ok(fields)
}

/// Reads rows back from [`to_csv`]'s text.
pub fn read_csv(text: &str) -> Result<Vec<CampaignRow>, CampaignError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let err = |line: usize, what: String| CampaignError::Csv {
        line: line + 1,
        what,
    };
    match lines.next() {
        Some((i, header)) => {
            let names = split_csv(header).map_err(|e| err(i, e))?;
            if names != COLUMNS {
                return Err(err(
                    i,
                    format!("header `{header}` is not {}", COLUMNS.join(",")),
                ));
            }
        }
        None => return Err(err(0, "no header line".into())),
    }
    lines
        .map(|(i, l)| {
            split_csv(l)
                .and_then(|cells| CampaignRow::from_csv_cells(&cells))
                .map_err(|e| err(i, e))
        })
        .collect()
}

/// Writes the rows to `w` as a pretty JSON array.
pub fn write_json(rows: &[CampaignRow], mut w: impl Write) -> Result<(), CampaignError> {
    serde_json::to_writer_pretty(&mut w, rows)?;
    w.write_all(b"\n")?;
    Ok(())
}

/// Reads rows back from [`write_json`]'s text.
pub fn read_json(text: &str) -> Result<Vec<CampaignRow>, CampaignError> {
    Ok(serde_json::from_str(text)?)
}
