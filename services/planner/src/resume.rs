//! The mission across planner restarts.
//!
//! The planner saves its mission ([`Snapshot`]) atomically to
//! `planner.mission` in the stack's runtime directory (`$RUNTIME_DIRECTORY`,
//! which systemd's `RuntimeDirectory=uam` makes `/run/uam`, kept across
//! restarts until reboot), at every phase change and every
//! [`SAVE_PERIOD_NS`] while the mission runs. A restarted planner reads it
//! back and, at its first valid state, decides ([`decide`]):
//! - it resumes where the mission was when the snapshot is of the same
//!   scenario, from the same clock (not stamped after the state), recent
//!   ([`MAX_AGE_NS`]), and the EE is near where it was ([`MAX_EE_MOVE_M`]);
//! - otherwise, when the gripper is or was closed (an object may be held),
//!   it holds where it is with the gripper closed;
//! - otherwise it starts the mission afresh.
//!
//! In no case does a restart open the gripper: opening is a mission
//! transition, never a default, and this mission has none.

use std::path::{Path, PathBuf};

use uam_msgs::{Phase, UamState};

use crate::mission::{Mission, MissionState};
use crate::params::PhaseParams;

/// File name of the snapshot in the runtime directory.
pub const FILE: &str = "planner.mission";
/// Format version of the snapshot.
pub const VERSION: u32 = 1;
/// Longest a snapshot is trusted after it was saved, ns of state time.
pub const MAX_AGE_NS: u64 = 30_000_000_000;
/// Farthest the EE may have moved from where the snapshot saw it, m.
pub const MAX_EE_MOVE_M: f64 = 0.5;
/// How often a running mission is saved besides its phase changes, ns.
pub const SAVE_PERIOD_NS: u64 = 100_000_000;

/// The identity a snapshot is tagged with: a hash of the mission's settings,
/// so that a snapshot is only resumed by a planner flying the same mission.
pub fn mission_id(m: &uam_config::Mission) -> String {
    // FNV-1a over the settings' JSON: stable across runs and builds.
    let text = serde_json::to_string(m).unwrap_or_default();
    let h = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("mission-{h:016x}")
}

/// What the planner saves.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Snapshot {
    /// [`VERSION`].
    pub version: u32,
    /// The mission it belongs to ([`mission_id`]).
    pub scenario: String,
    /// Stamp of the state it was saved at, ns.
    pub saved_at_ns: u64,
    /// The EE position at that state, m.
    pub ee_position_w_m: [f64; 3],
    /// The gripper commanded closed.
    pub gripper_closed: bool,
    /// The mission.
    pub mission: MissionState,
}

/// How a (re)started planner begins.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// Nothing saved: a new mission.
    Fresh,
    /// The saved mission goes on.
    Resumed {
        /// The phase it resumes in.
        phase: Phase,
    },
    /// Holding where it is, gripper closed: the snapshot is not trusted (or
    /// there is none) but the gripper is or was closed.
    HoldClosed {
        /// Why the snapshot is not used.
        why: String,
    },
    /// The snapshot is not trusted and the gripper is open: a new mission.
    Refused {
        /// Why.
        why: String,
    },
}

impl std::fmt::Display for Decision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Decision::Fresh => write!(f, "no saved mission: starting the mission"),
            Decision::Resumed { phase } => write!(f, "resuming the saved mission in phase {phase}"),
            Decision::HoldClosed { why } => write!(
                f,
                "not resuming ({why}); the gripper is closed: holding here, gripper kept closed"
            ),
            Decision::Refused { why } => {
                write!(f, "not resuming ({why}): starting the mission afresh")
            }
        }
    }
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Why `snap` cannot be trusted at state `s`, if it cannot.
fn distrust(snap: &Snapshot, s: &UamState, scenario: &str) -> Option<String> {
    let t = s.header.stamp_ns;
    if snap.version != VERSION {
        return Some(format!(
            "snapshot version {} (this planner reads {VERSION})",
            snap.version
        ));
    }
    if snap.scenario != scenario {
        return Some(format!(
            "saved by scenario `{}`, this is `{scenario}`",
            snap.scenario
        ));
    }
    if snap.saved_at_ns > t {
        return Some(format!(
            "saved at {:.3} s, after the state's {:.3} s: the clock started again",
            snap.saved_at_ns as f64 * 1e-9,
            t as f64 * 1e-9
        ));
    }
    let age = t - snap.saved_at_ns;
    if age > MAX_AGE_NS {
        return Some(format!(
            "saved {:.1} s ago (at most {:.0} s)",
            age as f64 * 1e-9,
            MAX_AGE_NS as f64 * 1e-9
        ));
    }
    let moved = distance(snap.ee_position_w_m, s.ee_position_w_m);
    if moved > MAX_EE_MOVE_M {
        return Some(format!(
            "the EE is {moved:.2} m from where it was saved (at most {MAX_EE_MOVE_M} m)"
        ));
    }
    if s.gripper_closed != 0 && !snap.gripper_closed {
        return Some("the gripper is closed but the saved mission had not closed it".into());
    }
    None
}

/// The mission a planner starts with at its first valid state `s`, from
/// what it read back (`None`: no file; `Err`: unreadable, with why).
pub fn decide(
    saved: Option<Result<Snapshot, String>>,
    s: &UamState,
    p: &PhaseParams,
    scenario: &str,
) -> (Mission, Decision) {
    let was_closed = matches!(&saved, Some(Ok(snap)) if snap.gripper_closed);
    let why = match saved {
        None => None,
        Some(Err(e)) => Some(e),
        Some(Ok(snap)) => match distrust(&snap, s, scenario) {
            None => match Mission::restore(p.clone(), &snap.mission) {
                Some(m) => {
                    let phase = m.phase();
                    return (m, Decision::Resumed { phase });
                }
                None => Some(format!("unknown phase `{}`", snap.mission.phase)),
            },
            Some(why) => Some(why),
        },
    };
    let closed = was_closed || s.gripper_closed != 0;
    match (why, closed) {
        (why, true) => (
            Mission::hold_here(p.clone(), s),
            Decision::HoldClosed {
                why: why.unwrap_or_else(|| "nothing saved".into()),
            },
        ),
        (None, false) => (Mission::new(p.clone()), Decision::Fresh),
        (Some(why), false) => (Mission::new(p.clone()), Decision::Refused { why }),
    }
}

/// The snapshot file in the runtime directory `dir`.
pub fn path_in(dir: &Path) -> PathBuf {
    dir.join(FILE)
}

/// Reads the snapshot at `path`: `None` when there is none.
pub fn load(path: &Path) -> Option<Result<Snapshot, String>> {
    match std::fs::read_to_string(path) {
        Ok(text) => Some(
            serde_json::from_str(&text).map_err(|e| format!("{}: unreadable: {e}", path.display())),
        ),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => Some(Err(format!("{}: {e}", path.display()))),
    }
}

/// Writes `snap` to `path` atomically (a temporary file renamed over it).
pub fn save(path: &Path, snap: &Snapshot) -> std::io::Result<()> {
    let tmp = path.with_extension("mission.tmp");
    let text = serde_json::to_string(snap).map_err(std::io::Error::other)?;
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, path)
}
