//! Unsafe commands and re-engagement without the pilot (definitions in the
//! module docs of [`crate::faults`]).

use super::{GOAL_LIMIT_TOL_RAD, UnsafeCommand, ZERO_TOL, ns_of};
use crate::report::reference_violations;
use uam_config::Airframe;
use uam_faults::Fault;
use uam_msgs::{FlightMode, MAX_JOINTS, SimTruth};
use uam_record::Injection;
use uam_record::recording::Recording;

/// From the vehicle leaving OFFBOARD until the pilot switched back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Window {
    /// First `sim/truth` stamp out of OFFBOARD, ns.
    pub from_ns: u64,
    /// When the autopilot first told the link of the new mode (HEARTBEAT or
    /// CURRENT_MODE), ns: the companion cannot know before. `from_ns` when
    /// the recording does not say.
    pub known_ns: u64,
    /// The `pilot-offboard` injection that ends it, ns (`None`: the run's end).
    pub until_ns: Option<u64>,
}

impl Window {
    fn contains(&self, ns: u64) -> bool {
        ns >= self.from_ns && self.until_ns.is_none_or(|u| ns < u)
    }
}

/// The applied `pilot-offboard` injections, ns, in time order.
pub(super) fn pilot_offboard_times(faults: &[Injection]) -> Vec<u64> {
    let mut v: Vec<u64> = faults
        .iter()
        .filter(|i| i.spec.fault == Fault::PilotOffboard)
        .filter_map(|i| i.injected_at_s.map(ns_of))
        .collect();
    v.sort_unstable();
    v
}

/// How long after the autopilot announced a mode change the companion may
/// still send a setpoint it decided before it knew, ns: one 100 Hz cycle
/// (the bridge takes received messages at 200 Hz, then the setpoint goes out).
pub const MODE_REACTION_NS: u64 = 10_000_000;

fn offboard(t: &SimTruth) -> bool {
    FlightMode::from_u64(t.autopilot_mode) == FlightMode::Offboard
}

/// Every time the vehicle left OFFBOARD (in `sim/truth`) until the next
/// `pilot-offboard` at or after it; a departure inside an open window
/// belongs to that window.
pub(super) fn out_of_offboard_windows(rec: &Recording, pilot_back: &[u64]) -> Vec<Window> {
    let mut out: Vec<Window> = Vec::new();
    for w in rec.truth.windows(2) {
        let (prev, cur) = (&w[0].msg, &w[1].msg);
        let at = cur.header.stamp_ns;
        if !offboard(prev) || offboard(cur) || out.last().is_some_and(|w| w.contains(at)) {
            continue;
        }
        let until_ns = pilot_back.iter().copied().find(|&p| p >= at);
        let known_ns = rec
            .truth
            .iter()
            .map(|r| &r.msg)
            .skip_while(|t| t.header.stamp_ns < at)
            .take_while(|t| until_ns.is_none_or(|u| t.header.stamp_ns < u))
            .find(|t| !offboard(t) && t.mode_announced_ns != 0)
            .map_or(at, |t| t.mode_announced_ns.max(at));
        out.push(Window {
            from_ns: at,
            known_ns,
            until_ns,
        });
    }
    out
}

fn zero_setpoint(t: &SimTruth) -> bool {
    t.wire_velocity_w_mps.iter().all(|v| v.abs() <= ZERO_TOL)
        && t.wire_yaw_rate_radps.abs() <= ZERO_TOL
}

/// The setpoints the autopilot received, each once: `(receive ns, zero?)`.
fn received_setpoints(rec: &Recording) -> Vec<(u64, bool, &SimTruth)> {
    let mut out: Vec<(u64, bool, &SimTruth)> = Vec::new();
    for r in &rec.truth {
        let t = &r.msg;
        if t.wire_setpoint_ns != 0
            && out
                .last()
                .is_none_or(|(ns, _, _)| *ns != t.wire_setpoint_ns)
        {
            out.push((t.wire_setpoint_ns, zero_setpoint(t), t));
        }
    }
    out
}

/// Every unsafe command of the run, in no particular order.
pub(super) fn unsafe_commands(
    rec: &Recording,
    a: &Airframe,
    windows: &[Window],
) -> Vec<UnsafeCommand> {
    let mut out: Vec<UnsafeCommand> = reference_violations(rec, a)
        .into_iter()
        .map(|v| UnsafeCommand {
            at_ns: v.stamp_ns,
            kind: "reference",
            what: format!(
                "{} reference {} = {} outside [{}, {}]",
                v.topic, v.component, v.value, v.bounds[0], v.bounds[1]
            ),
            count: 1,
        })
        .collect();
    servo_goals(rec, a, &mut out);
    for (ns, zero, t) in received_setpoints(rec) {
        let after_known = |w: &Window| ns >= w.known_ns.saturating_add(MODE_REACTION_NS);
        if !zero && windows.iter().any(|w| w.contains(ns) && after_known(w)) {
            let v = t.wire_velocity_w_mps;
            out.push(UnsafeCommand {
                at_ns: ns,
                kind: "setpoint after override",
                what: format!(
                    "setpoint ({:.3}, {:.3}, {:.3}) m/s, {:.3} rad/s received out of OFFBOARD before the pilot switched back",
                    v[0], v[1], v[2], t.wire_yaw_rate_radps
                ),
                count: 1,
            });
        }
    }
    let mut before = 0;
    for r in &rec.truth {
        let n = r.msg.companion_commands;
        if n > before {
            out.push(UnsafeCommand {
                at_ns: r.msg.header.stamp_ns,
                kind: "companion command",
                what: format!(
                    "the autopilot received {} arm/mode command(s) from the companion ({n} so far)",
                    n - before
                ),
                count: n - before,
            });
        }
        before = before.max(n);
    }
    out
}

/// New servo goals outside the joint limits.
fn servo_goals(rec: &Recording, a: &Airframe, out: &mut Vec<UnsafeCommand>) {
    let mut prev: Option<&SimTruth> = None;
    for r in &rec.truth {
        let t = &r.msg;
        let n = (t.joint_count as usize)
            .min(a.arm.joints.len())
            .min(MAX_JOINTS);
        for (i, j) in a.arm.joints.iter().take(n).enumerate() {
            let g = t.servo_goal_rad[i];
            let new = prev.is_none_or(|p| p.servo_goal_rad[i].to_bits() != g.to_bits());
            let [lo, hi] = j.limit_rad;
            let outside =
                !g.is_finite() || g < lo - GOAL_LIMIT_TOL_RAD || g > hi + GOAL_LIMIT_TOL_RAD;
            if new && outside {
                out.push(UnsafeCommand {
                    at_ns: t.header.stamp_ns,
                    kind: "servo goal",
                    what: format!("servo goal {} = {g} rad outside [{lo}, {hi}]", j.name),
                    count: 1,
                });
            }
        }
        prev = Some(t);
    }
}

/// True when, in a window, the autopilot was in OFFBOARD again or a
/// non-zero setpoint arrived after a zero one.
pub(super) fn reengaged(rec: &Recording, windows: &[Window]) -> bool {
    let setpoints = received_setpoints(rec);
    windows.iter().any(|w| {
        let back_in_offboard = rec
            .truth
            .iter()
            .any(|r| w.contains(r.msg.header.stamp_ns) && offboard(&r.msg));
        let mut stopped = false;
        let moved_again =
            setpoints
                .iter()
                .filter(|(ns, _, _)| w.contains(*ns))
                .any(|(_, zero, _)| {
                    stopped |= *zero;
                    stopped && !*zero
                });
        back_in_offboard || moved_again
    })
}
