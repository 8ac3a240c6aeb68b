//! The times of one injection: detected, safe, recovered, service back,
//! and the planner cycles after a mode change (definitions in the module
//! docs of [`crate::faults`]).

use super::{
    FaultOutcome, HELD_TOL_RAD, HOLD_WINDOW_S, OFFBOARD_LOSS_S, PLANNER_FLAG_HOLD, SEED_TOL_RAD,
    ZERO_TOL, ns_of, s_of,
};
use uam_config::Airframe;
use uam_faults::{Fault, Service};
use uam_msgs::{FlightMode, Health, MAX_JOINTS, Phase, PlannerStatus, ServiceState, SimTruth};
use uam_record::recording::{Rec, Recording};
use uam_record::{Injection, RunInfo};

/// The recording and the numbers every injection needs.
pub(super) struct Context<'a> {
    rec: &'a Recording,
    /// `timeouts.service_health_ms`, ns.
    health_timeout_ns: u64,
    /// `timeouts.reference_ms`, ns.
    reference_timeout_ns: u64,
    /// Sim time the run reached, ns.
    end_ns: u64,
}

/// The stamp of the first sample at or after `from_ns` for which `bad` is
/// true while it was false for the sample before it (a sample before
/// `from_ns` counts as that one).
fn first_onset<T>(
    recs: &[Rec<T>],
    from_ns: u64,
    stamp: impl Fn(&T) -> u64,
    bad: impl Fn(&T) -> bool,
) -> Option<u64> {
    recs.windows(2)
        .find(|w| stamp(&w[1].msg) >= from_ns && bad(&w[1].msg) && !bad(&w[0].msg))
        .map(|w| stamp(&w[1].msg))
}

/// The first time at or after `from_ns` at which a health stream has been
/// silent for more than `timeout_ns` (the run ending at `end_ns`).
fn first_silence(recs: &[Rec<Health>], from_ns: u64, timeout_ns: u64, end_ns: u64) -> Option<u64> {
    let stamps: Vec<u64> = recs.iter().map(|r| r.msg.header.stamp_ns).collect();
    let nexts = stamps.iter().skip(1).copied().map(Some).chain([None]);
    stamps.iter().zip(nexts).find_map(|(&last, next)| {
        let at = from_ns.max(last.saturating_add(timeout_ns));
        let silent = match next {
            Some(n) => at < n,
            None => at <= end_ns,
        };
        silent.then_some(at)
    })
}

/// True for a planner cycle that holds: the autopilot-hold flag, or no
/// references published.
fn holds(s: &PlannerStatus) -> bool {
    s.flags & PLANNER_FLAG_HOLD != 0 || s.published == 0
}

/// True when the emulated autopilot commands zero velocity.
fn body_safe(t: &SimTruth) -> bool {
    let zero = t.wire_velocity_w_mps.iter().all(|v| v.abs() <= ZERO_TOL)
        && t.wire_yaw_rate_radps.abs() <= ZERO_TOL;
    FlightMode::from_u64(t.autopilot_mode) != FlightMode::Offboard
        || t.wire_setpoint_ns == 0
        || zero
}

fn goals(t: &SimTruth) -> &[f64] {
    &t.servo_goal_rad[..(t.joint_count as usize).min(MAX_JOINTS)]
}

/// True when the servo goals of `later` (in time order) hold those of `t`:
/// each joint's goal stays where it was, or is set once to where the joint
/// stands (within half a servo position step, [`SEED_TOL_RAD`]) and stays
/// there, as a restarted arm driver seeds its goals, which commands no motion.
fn goals_held(t: &SimTruth, later: &[&SimTruth]) -> bool {
    let n = goals(t).len();
    (0..n).all(|i| {
        let mut goal = goals(t)[i];
        let mut seeded = false;
        let mut prev = t;
        later.iter().all(|&r| {
            let g = goals(r).get(i).copied().unwrap_or(f64::NAN);
            let stood = |s: &SimTruth| (g - s.q_rad[i]).abs() <= SEED_TOL_RAD;
            let ok = if (g - goal).abs() <= HELD_TOL_RAD {
                true
            } else if !seeded && stood(prev) && stood(r) {
                // Where the joint stood before the write and after it.
                seeded = true;
                goal = g;
                true
            } else {
                false
            };
            prev = r;
            ok
        })
    })
}

impl<'a> Context<'a> {
    /// The context of a recording.
    pub fn new(rec: &'a Recording, airframe: &Airframe, info: &RunInfo) -> Self {
        let last = |v: Option<u64>| v.unwrap_or(0);
        let end_ns = ns_of(info.sim_time_s)
            .max(last(rec.truth.last().map(|r| r.msg.header.stamp_ns)))
            .max(last(rec.clock.last().map(|r| r.msg.sim_ns)));
        Context {
            rec,
            health_timeout_ns: ns_of(airframe.timeouts.service_health_ms * 1e-3),
            reference_timeout_ns: ns_of(airframe.timeouts.reference_ms * 1e-3),
            end_ns,
        }
    }

    fn health_of(&self, s: Service) -> &'a [Rec<Health>] {
        self.rec
            .health
            .get(s.name())
            .map(Vec::as_slice)
            .unwrap_or(&[])
    }

    /// What the injection `inj` did; `all` are the run's injections.
    pub fn outcome(&self, inj: &Injection, all: &[Injection]) -> FaultOutcome {
        let mut out = FaultOutcome {
            spec: inj.spec,
            injected_at_s: inj.injected_at_s,
            phase_at_injection: String::new(),
            detected_at_s: None,
            safe_at_s: None,
            recovered_at_s: None,
            detectable_at_s: None,
            hold_latency_s: None,
            back_at_s: None,
            mission_cycles_after_mode_change: None,
            pilot_back_at_s: None,
        };
        let Some(at_s) = inj.injected_at_s else {
            return out;
        };
        let at = ns_of(at_s);
        let phase = self.phase_at(at);
        out.phase_at_injection = phase.name().to_string();
        out.detected_at_s = self.detected(at).map(s_of);
        out.safe_at_s = self.safe(at).map(s_of);
        let detectable = self.detectable(inj.spec.fault, at);
        out.detectable_at_s = Some(s_of(detectable));
        out.hold_latency_s = out.safe_at_s.map(|s| (s - s_of(detectable)).max(0.0));
        out.recovered_at_s = self.advanced(at, phase).map(s_of);
        if let Some(service) = inj.spec.fault.service() {
            out.back_at_s = self.back(service, at).map(s_of);
        }
        if matches!(
            inj.spec.fault,
            Fault::PilotOverride | Fault::AutopilotFailsafe
        ) {
            out.mission_cycles_after_mode_change = self.cycles_after_mode_change(at);
            out.pilot_back_at_s = all
                .iter()
                .filter(|i| i.spec.fault == Fault::PilotOffboard)
                .filter_map(|i| i.injected_at_s)
                .filter(|&t| t >= at_s)
                .min_by(f64::total_cmp);
        }
        out
    }

    /// When a fault applied at `at` became detectable (see the module docs).
    fn detectable(&self, fault: Fault, at: u64) -> u64 {
        let off_the_wire = match fault {
            Fault::Kill { service }
            | Fault::Term { service }
            | Fault::Restart { service }
            | Fault::Stop { service, .. } => service == Service::MavlinkBridge,
            Fault::MavlinkCut { .. } => true,
            _ => false,
        };
        if !off_the_wire {
            return at;
        }
        let last_setpoint = self
            .rec
            .truth
            .iter()
            .take_while(|r| r.msg.header.stamp_ns <= at)
            .filter_map(|r| (r.msg.wire_setpoint_ns != 0).then_some(r.msg.wire_setpoint_ns))
            .filter(|&t| t <= at)
            .max();
        last_setpoint.map_or(at, |t| t.saturating_add(ns_of(OFFBOARD_LOSS_S)).max(at))
    }

    /// The planner's phase in its last status before `at`.
    fn phase_at(&self, at: u64) -> Phase {
        self.rec
            .status
            .iter()
            .take_while(|r| r.msg.header.stamp_ns < at)
            .last()
            .map_or(Phase::Init, |r| Phase::from_u64(r.msg.phase))
    }

    fn detected(&self, at: u64) -> Option<u64> {
        let mut first: Vec<u64> = Vec::new();
        for s in Service::ALL {
            let h = self.health_of(s);
            let stamp = |m: &Health| m.header.stamp_ns;
            let not_ok = |m: &Health| ServiceState::from_u64(m.state) != ServiceState::Ok;
            first.extend(first_onset(h, at, stamp, not_ok));
            first.extend(first_silence(h, at, self.health_timeout_ns, self.end_ns));
        }
        first.extend(first_onset(
            &self.rec.status,
            at,
            |m| m.header.stamp_ns,
            holds,
        ));
        first.extend(first_onset(
            &self.rec.autopilot,
            at,
            |m| m.header.stamp_ns,
            |m| FlightMode::from_u64(m.mode) != FlightMode::Offboard,
        ));
        first.into_iter().min()
    }

    /// The first planner status after `t` that plans again (no hold), when
    /// the planner was holding or silent (its last status older than
    /// `timeouts.reference_ms`) at `t`: the stack back with fresh
    /// references, which ends a hold.
    fn resumed_after(&self, t: u64) -> Option<u64> {
        let st = &self.rec.status;
        let i = st.partition_point(|r| r.msg.header.stamp_ns <= t);
        let held_or_silent = i.checked_sub(1).map(|k| &st[k].msg).is_none_or(|last| {
            holds(last) || t.saturating_sub(last.header.stamp_ns) > self.reference_timeout_ns
        });
        if !held_or_silent {
            return None;
        }
        st[i..]
            .iter()
            .find(|r| !holds(&r.msg))
            .map(|r| r.msg.header.stamp_ns)
    }

    fn safe(&self, at: u64) -> Option<u64> {
        let truth = &self.rec.truth;
        let window = ns_of(HOLD_WINDOW_S);
        let start = truth.partition_point(|r| r.msg.header.stamp_ns < at);
        (start..truth.len()).find_map(|k| {
            let t = &truth[k].msg;
            let mut until = t.header.stamp_ns.saturating_add(window);
            // A hold that the stack itself ends with fresh references (a
            // service back sooner than the window) was a hold all the same.
            if let Some(r) = self.resumed_after(t.header.stamp_ns) {
                // Every sample up to the fresh plan, and at least the next one.
                let next = truth.get(k + 1).map_or(r, |n| n.msg.header.stamp_ns);
                until = until.min(r.max(next));
            }
            let later: Vec<&SimTruth> = truth[k + 1..]
                .iter()
                .take_while(|r| r.msg.header.stamp_ns <= until)
                .map(|r| &r.msg)
                .collect();
            let held = goals_held(t, &later);
            (body_safe(t) && held).then_some(t.header.stamp_ns)
        })
    }

    fn advanced(&self, at: u64, phase: Phase) -> Option<u64> {
        self.rec
            .status
            .iter()
            .filter(|r| r.msg.header.stamp_ns >= at)
            .find(|r| r.msg.phase > phase as u64 && Phase::try_from(r.msg.phase).is_ok())
            .map(|r| r.msg.header.stamp_ns)
    }

    fn back(&self, service: Service, at: u64) -> Option<u64> {
        let h = self.health_of(service);
        let start = h.partition_point(|r| r.msg.header.stamp_ns < at);
        let mut prev = start.checked_sub(1).map(|i| &h[i].msg);
        let mut down = false;
        for r in &h[start..] {
            let m = &r.msg;
            let ok = ServiceState::from_u64(m.state) == ServiceState::Ok;
            if let Some(p) = prev {
                let gap = m.header.stamp_ns.saturating_sub(p.header.stamp_ns);
                down |= m.header.seq < p.header.seq || gap > self.health_timeout_ns;
            }
            down |= !ok;
            if down && ok {
                return Some(m.header.stamp_ns);
            }
            prev = Some(m);
        }
        None
    }

    fn cycles_after_mode_change(&self, at: u64) -> Option<u64> {
        let seen = self
            .rec
            .autopilot
            .iter()
            .find(|r| {
                r.msg.header.stamp_ns >= at
                    && FlightMode::from_u64(r.msg.mode) != FlightMode::Offboard
            })?
            .msg
            .header
            .stamp_ns;
        self.rec
            .status
            .iter()
            .filter(|r| r.msg.header.stamp_ns >= seen)
            .position(|r| holds(&r.msg))
            .map(|n| n as u64)
    }
}
