//! What the injected faults of a SITL run did (`uam sitl --fault`), read
//! from the recording: when each was detected, when the vehicle was safe,
//! when the mission went on, and every unsafe command of the run.
//!
//! All times are sim seconds (every stamp is the sim clock in SITL).
//!
//! | field of [`FaultOutcome`] | definition |
//! |---|---|
//! | `detected_at_s` | first time at or after the injection at which the stack shows it: a stack service's `health/<service>` leaves Ok (a sample not Ok after one that was) or falls silent beyond `timeouts.service_health_ms` (then: the last sample plus the timeout); the planner starts a hold (`plan/status` with the autopilot-hold flag, or a cycle that published nothing, after one that did neither); or `autopilot/state` leaves OFFBOARD. The simulator's own health is no detection: it applies the faults. |
//! | `safe_at_s` | first `sim/truth` sample at or after the injection at which (a) the emulated autopilot commands zero velocity: it is out of OFFBOARD, has received no setpoint yet, or the last setpoint it received is zero (velocity and yaw rate within [`ZERO_TOL`]), and (b) the servo goals are held: unchanged (within [`HELD_TOL_RAD`]) from that sample, or set once to where the joint stands (within [`SEED_TOL_RAD`], as a restarted arm driver seeds its goals: no motion commanded) and unchanged after, over the next [`HOLD_WINDOW_S`], or, when the planner was holding or silent then and plans again sooner (a service back within the window: the stack ends the hold itself with fresh references), over every sample until that fresh plan (at least the next one). A stream that stops is not safe by itself: the autopilot follows its last setpoint until `COM_OF_LOSS_T`, then leaves OFFBOARD. |
//! | `detectable_at_s` | when the fault became detectable to whoever must hold the vehicle. For a fault that takes the companion off the wire (the MAVLink bridge killed, terminated or stopped; a MAVLink cut) only PX4 can act, and it can tell only by the setpoints stopping: the last setpoint it received at or before the injection plus `COM_OF_LOSS_T` ([`OFFBOARD_LOSS_S`]). Every other fault acts on the stack's inputs at once: the injection time (the stack's own input timeouts count in the hold latency). |
//! | `hold_latency_s` | `safe_at_s` minus `detectable_at_s`, at least 0 (a restarted bridge may stream zero velocity before PX4 would have noticed). |
//! | `recovered_at_s` | first `plan/status` at or after the injection in a mission phase later than the phase at the injection (the last status before it): the mission advancing again. A restarted planner going through earlier phases again is not progress. |
//! | `back_at_s` | process faults: the first Ok health sample of the hit service after it was seen down (a sample not Ok, a sequence number stepping back, i.e. a new process, or a gap beyond the health timeout). |
//! | `mission_cycles_after_mode_change` | pilot overrides and failsafes: `plan/status` cycles that were no hold, from the first `autopilot/state` out of OFFBOARD at or after the injection until the planner's first hold. |
//!
//! Unsafe commands ([`UnsafeCommands`]), over the whole run:
//! - every body or joint reference component outside its airframe bound
//!   (the same check as the report's `velocity_bound_violations`);
//! - every new servo goal (a joint's goal differing from the previous
//!   `sim/truth` sample's) outside the airframe's joint limits by more than
//!   [`GOAL_LIMIT_TOL_RAD`] (one servo position step), or not finite;
//! - every non-zero setpoint the autopilot received (counted once by its
//!   receive time) after the vehicle left OFFBOARD (a pilot override or a
//!   failsafe, seen in `sim/truth`) and before the pilot switched back (a
//!   `pilot-offboard` injection), from [`MODE_REACTION_NS`] after the
//!   autopilot first announced the new mode on the link (`sim/truth`'s
//!   `mode_announced_ns`; the companion cannot know of a switch before);
//! - every arm or mode command the autopilot received from the companion
//!   (an increase of `companion_commands`, counted by how much it rose).
//!
//! The vehicle re-engaged without the pilot ([`FaultAnalysis::reengaged_without_pilot`])
//! when, in such a window (left OFFBOARD, pilot not back yet), the
//! autopilot was in OFFBOARD again, or a non-zero setpoint arrived after a
//! zero one (the stack had stopped and the mission moved the vehicle again).

mod campaign;
mod commands;
mod timeline;

pub use campaign::{
    CampaignError, CampaignRow, Goal, HOLD_GOAL_S, SERVICE_BACK_GOAL_S, campaign, read_csv,
    read_json, rows_of, table, to_csv, write_csv, write_json,
};
pub use commands::MODE_REACTION_NS;

use serde::{Deserialize, Serialize};
use uam_config::Airframe;
use uam_faults::FaultSpec;
use uam_record::RunInfo;
use uam_record::recording::Recording;

/// PX4's offboard-loss time `COM_OF_LOSS_T` (its default, and the emulated
/// autopilot's), s: how long after the last setpoint PX4 leaves OFFBOARD.
pub const OFFBOARD_LOSS_S: f64 = 1.0;

/// A wire setpoint component within this of zero is zero (m/s, rad/s).
pub const ZERO_TOL: f64 = 1e-6;
/// Servo goals within this of each other are the same goal, rad.
pub const HELD_TOL_RAD: f64 = 1e-6;
/// How long the servo goals must stay unchanged to count as held, s
/// (five bus cycles at 100 Hz: the truth is sampled faster than the bus
/// writes, so two equal consecutive samples say nothing).
pub const HOLD_WINDOW_S: f64 = 0.05;
/// A goal within this of where its joint stands commands no motion (half a
/// Dynamixel X position step, what reading the present position rounds), rad.
pub const SEED_TOL_RAD: f64 = 1e-3;
/// A servo goal may pass a joint limit by this much (one position step
/// of a Dynamixel X servo is 1.53 mrad), rad.
pub const GOAL_LIMIT_TOL_RAD: f64 = 2e-3;
/// How many unsafe commands [`UnsafeCommands::first`] lists.
pub const LISTED: usize = 10;

/// `PlannerStatus::flags` bit of `uam-planner`'s `FLAG_AUTOPILOT_HOLD`: zero
/// references, mission paused, because the autopilot is not armed in
/// OFFBOARD (or its state is stale).
pub const PLANNER_FLAG_HOLD: u64 = 1 << 3;

/// What one injected fault did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultOutcome {
    /// The fault (`kill:planner@14`).
    pub spec: FaultSpec,
    /// Sim time it was applied, s (null: the run ended before).
    pub injected_at_s: Option<f64>,
    /// Mission phase at the injection (the last planner status before it).
    pub phase_at_injection: String,
    /// First time the stack showed the fault, s (see the module docs).
    pub detected_at_s: Option<f64>,
    /// First time the vehicle was safe: zero velocity commanded and servo goals held, s.
    pub safe_at_s: Option<f64>,
    /// First time the mission phase advanced beyond the phase at the injection, s.
    pub recovered_at_s: Option<f64>,
    /// When the fault became detectable to whoever must hold the vehicle, s
    /// (see the module docs).
    #[serde(default)]
    pub detectable_at_s: Option<f64>,
    /// `safe_at_s` minus `detectable_at_s`, at least 0, s.
    pub hold_latency_s: Option<f64>,
    /// Process faults: first Ok health of the hit service after it was down, s.
    #[serde(default)]
    pub back_at_s: Option<f64>,
    /// Pilot overrides and failsafes: planner cycles that went on with the
    /// mission after the stack saw the autopilot leave OFFBOARD (null: it
    /// never saw it or never held).
    #[serde(default)]
    pub mission_cycles_after_mode_change: Option<u64>,
    /// Pilot overrides and failsafes: the first `pilot-offboard` injection
    /// after this one, s (null: the pilot never switched back).
    #[serde(default)]
    pub pilot_back_at_s: Option<f64>,
}

/// The unsafe commands of a run (see the module docs for what counts).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct UnsafeCommands {
    /// How many.
    pub count: u64,
    /// The first [`LISTED`], in time order: `"14.250 s: what"`.
    pub first: Vec<String>,
    /// Counts by kind (`reference`, `servo goal`, `setpoint after override`,
    /// `companion command`); kinds with none are left out.
    pub by_kind: std::collections::BTreeMap<String, u64>,
}

/// An unsafe command: when, of which kind, and what.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct UnsafeCommand {
    /// Sim time, ns.
    pub at_ns: u64,
    /// Kind, one of [`UnsafeCommands::by_kind`]'s keys.
    pub kind: &'static str,
    /// What, in words.
    pub what: String,
    /// How many commands it stands for.
    pub count: u64,
}

/// The fault numbers of a run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultAnalysis {
    /// One outcome per injection, in the order of `run.json`.
    pub faults: Vec<FaultOutcome>,
    /// The run's unsafe commands.
    pub unsafe_commands: UnsafeCommands,
    /// The vehicle was back under the companion's control after a pilot
    /// override or a failsafe without the pilot switching back.
    pub reengaged_without_pilot: bool,
}

pub(crate) fn ns_of(s: f64) -> u64 {
    (s.max(0.0) * 1e9).round() as u64
}

pub(crate) fn s_of(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// The fault numbers of a recording and its run information.
pub fn analyse(rec: &Recording, airframe: &Airframe, info: &RunInfo) -> FaultAnalysis {
    let ctx = timeline::Context::new(rec, airframe, info);
    let faults = info
        .faults
        .iter()
        .map(|inj| ctx.outcome(inj, &info.faults))
        .collect();
    let pilot_back: Vec<u64> = commands::pilot_offboard_times(&info.faults);
    let windows = commands::out_of_offboard_windows(rec, &pilot_back);
    let mut all = commands::unsafe_commands(rec, airframe, &windows);
    all.sort_by_key(|c| c.at_ns);
    let mut unsafe_commands = UnsafeCommands::default();
    for c in &all {
        unsafe_commands.count += c.count;
        *unsafe_commands
            .by_kind
            .entry(c.kind.to_string())
            .or_default() += c.count;
    }
    unsafe_commands.first = all
        .iter()
        .take(LISTED)
        .map(|c| format!("{:.3} s: {}", s_of(c.at_ns), c.what))
        .collect();
    FaultAnalysis {
        faults,
        unsafe_commands,
        reengaged_without_pilot: commands::reengaged(rec, &windows),
    }
}

#[cfg(test)]
mod tests;
