//! The numbers of a SITL run (`report.json`), computed from its recording.
//!
//! | field | from |
//! |---|---|
//! | `grasped`, `grasp_time_s`, `ee_error_at_grasp_m` | the last `sim/truth` |
//! | `velocity_bound_violations` | every published reference component outside its airframe bound by more than 1e-6 (a non-finite value counts) |
//! | `joint_limit_max_excess_rad` | every measured joint state: the largest distance beyond a limit (≥ 0) |
//! | `cog_shift_at_motion_start_m` | `sim/truth` at the first sample at or after the target's start: one sample, the end of the steady phase |
//! | `cog_shift_while_moving_m` | `sim/truth` from the target's start to the grasp (or the run's end): p50, p99, max |
//! | `hqp_solve_us` | `plan/status` of the cycles that published references |
//! | `latency_us` | `trace/hops`: transport `a->b` (receive minus the previous hop's send) and processing `b` (send minus receive); every distinct hop counted once |
//! | `end_to_end_us` | `trace/hops`: the sink's send minus the trace origin, overall and by sink |
//! | `messages_lost` | forward gaps of `header.seq` per publisher (a backward step is a restarted publisher; `sim/clock` is sampled and not counted) |
//! | `chatter_flips` | a reference component on one bound and on the opposite bound in the next message |
//! | `faults`, `unsafe_commands`, `reengaged_without_pilot` | the injections of `run.json` and the recording ([`crate::faults`]) |
//! | `restarts` | `run.json` |
//! | `cpu_percent`, `cpu_percent_stack`, `cpu_percent_all`, `cpu_window_s` | `run.json`: user + system time of each process over the steady window, % of one core |
//! | `scheduler` | `run.json`: each process's scheduling policy and priority (`SCHED_FIFO 10`) |
//! | `object_dropped`, `object_final_position_m` | the last `sim/truth` (the target is the object) |
//!
//! Times of phases and the grasp are sim seconds (the stamps of sim-clock mode).

use crate::faults::{self, FaultOutcome, UnsafeCommands};
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use uam_config::{Airframe, Scenario};
use uam_msgs::{Message, NodeId, Phase, topics};
use uam_record::RunInfo;
use uam_record::recording::{Rec, Recording, Visit};

/// Tolerance of the bound checks, in the bound's unit.
pub const BOUND_TOL: f64 = 1e-6;

/// p50, p99 and maximum of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Quantiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum.
    pub max: f64,
    /// Number of values.
    pub count: u64,
}

/// A latency distribution, µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Latency {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
    /// Number of samples.
    pub count: u64,
}

/// `report.json`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Report {
    /// The gripper closed on the object.
    pub grasped: bool,
    /// Sim time of the grasp, s (null without a grasp).
    pub grasp_time_s: Option<f64>,
    /// EE-to-target distance when the gripper closed, m (null without a grasp).
    pub ee_error_at_grasp_m: Option<f64>,
    /// The grasp through the gripper servo, stamps of `arm/joint_state` and
    /// `plan/status`, s (null when it did not happen, or without a gripper
    /// servo): the first joint state commanded closed ...
    pub gripper_closed_s: Option<f64>,
    /// ... the first reporting the measured hold ...
    pub gripper_holding_s: Option<f64>,
    /// ... and the first planner status of the rise (the disengage phase).
    pub rise_s: Option<f64>,
    /// Reference components outside their bounds, over every published reference.
    pub velocity_bound_violations: u64,
    /// Largest distance of a measured joint angle beyond its limit, rad (≥ 0).
    pub joint_limit_max_excess_rad: f64,
    /// CoG shift when the target starts to move, m (null if the run ended
    /// before): one sample, at the end of the steady phase.
    pub cog_shift_at_motion_start_m: Option<f64>,
    /// CoG shift over every sample from the target's start to the grasp (or
    /// the run's end), m: the approach, where the EE task leaves the CoG
    /// task little room.
    #[serde(default)]
    pub cog_shift_while_moving_m: Quantiles,
    /// HQP solve times of the publishing cycles, µs.
    pub hqp_solve_us: Quantiles,
    /// Latency per hop, µs: transports `a->b` and processing `b`.
    pub latency_us: BTreeMap<String, Latency>,
    /// Mocap sample to wire, µs, over both sinks.
    pub end_to_end_us: Latency,
    /// Mocap sample to wire, µs, by sink node name.
    pub end_to_end_by_sink_us: BTreeMap<String, Latency>,
    /// Messages missing from the recording (sequence gaps).
    pub messages_lost: u64,
    /// Sequence gaps by topic (only topics with a gap).
    pub messages_lost_by_topic: BTreeMap<String, u64>,
    /// Reference components that flipped from one bound to the opposite one.
    pub chatter_flips: u64,
    /// Sim seconds per wall second.
    pub speed: f64,
    /// Planner mode.
    pub mode: String,
    /// How the run ended.
    pub ended: String,
    /// Sim time reached, s.
    pub sim_time_s: f64,
    /// Sim time each phase was first reported by the planner, s.
    pub phase_times_s: BTreeMap<String, f64>,
    /// Largest amount by which a finite reference passed its bound (0 when none did).
    pub bound_violation_max: f64,
    /// Reference components that were not finite (each also a violation).
    pub non_finite_references: u64,
    /// 99th percentile of the level-1 (EE task) residual norm, published cycles.
    pub level1_residual_p99: f64,
    /// Range of each measured joint angle, `[min, max]` rad, by joint name.
    pub joint_range_rad: BTreeMap<String, [f64; 2]>,
    /// Number of messages in the recording, by topic.
    pub messages_by_topic: BTreeMap<String, u64>,
    /// What each injected fault did (empty for a run without faults); see
    /// [`crate::faults`] for the definitions.
    #[serde(default)]
    pub faults: Vec<FaultOutcome>,
    /// How often the launcher restarted each service (`run.json`).
    #[serde(default)]
    pub restarts: BTreeMap<String, u32>,
    /// The object left the opened gripper away from its support (the last `sim/truth`).
    #[serde(default)]
    pub object_dropped: bool,
    /// Where the object ended, ENU, m (the last `sim/truth`; null without one).
    #[serde(default)]
    pub object_final_position_m: Option<[f64; 3]>,
    /// CPU use per process over the steady window, % of one core (user +
    /// system, `/proc/<pid>/stat`; empty when not measured).
    #[serde(default)]
    pub cpu_percent: BTreeMap<String, f64>,
    /// The stack's services together (not the simulator or the
    /// launcher), % of one core.
    #[serde(default)]
    pub cpu_percent_stack: f64,
    /// Every process of the run, % of one core.
    #[serde(default)]
    pub cpu_percent_all: f64,
    /// Each process's scheduling over the window (`SCHED_OTHER`,
    /// `SCHED_FIFO 10` with `runtime.rt_priority = 10`).
    #[serde(default)]
    pub scheduler: BTreeMap<String, String>,
    /// Wall seconds of the window the CPU use is measured over.
    #[serde(default)]
    pub cpu_window_s: f64,
    /// Commands that should never have been sent or received (see [`crate::faults`]).
    #[serde(default)]
    pub unsafe_commands: UnsafeCommands,
    /// After a pilot override or a failsafe, the vehicle was back under the
    /// companion's control before the pilot switched back to OFFBOARD.
    #[serde(default)]
    pub reengaged_without_pilot: bool,
}

/// Computes the report of a recording.
pub fn compute(
    rec: &Recording,
    airframe: &Airframe,
    scenario: &Scenario,
    info: &RunInfo,
) -> Report {
    let last_truth = rec.truth.last().map(|r| r.msg);
    let grasped = last_truth.is_some_and(|t| t.grasped != 0);
    let (violations, violation_max, non_finite) = bound_violations(rec, airframe);
    let (lost, lost_by_topic) = messages_lost(rec);
    let hop = hop_latencies(rec);
    let faults = faults::analyse(rec, airframe, info);
    let gripper_closed_s =
        first_joint_state(rec, |j| j.gripper_configured != 0 && j.gripper_closed != 0);
    Report {
        grasped,
        grasp_time_s: last_truth
            .filter(|_| grasped)
            .map(|t| t.grasp_time_ns as f64 * 1e-9),
        ee_error_at_grasp_m: last_truth
            .filter(|_| grasped)
            .map(|t| t.ee_error_at_grasp_m),
        gripper_closed_s,
        gripper_holding_s: gripper_closed_s.and(first_joint_state(rec, |j| {
            j.gripper_configured != 0 && j.gripper_holding != 0
        })),
        rise_s: gripper_closed_s.and(
            rec.status
                .iter()
                .find(|r| r.msg.phase == uam_msgs::Phase::Disengage as u64)
                .map(|r| r.msg.header.stamp_ns as f64 * 1e-9),
        ),
        velocity_bound_violations: violations,
        joint_limit_max_excess_rad: joint_limit_excess(rec, airframe),
        cog_shift_at_motion_start_m: cog_shift_at(rec, scenario.sim.target.start_s),
        cog_shift_while_moving_m: cog_shift_between(
            rec,
            scenario.sim.target.start_s,
            last_truth
                .filter(|_| grasped)
                .map_or(u64::MAX, |t| t.grasp_time_ns),
        ),
        hqp_solve_us: quantiles(
            rec.status
                .iter()
                .filter(|s| s.msg.published != 0)
                .map(|s| s.msg.solve_time_us)
                .collect(),
        ),
        latency_us: hop.per_hop,
        end_to_end_us: hop.end_to_end,
        end_to_end_by_sink_us: hop.by_sink,
        messages_lost: lost,
        messages_lost_by_topic: lost_by_topic,
        chatter_flips: chatter_flips(rec, airframe),
        speed: info.speed,
        mode: info.mode.clone(),
        ended: info.ended.to_string(),
        sim_time_s: info.sim_time_s,
        phase_times_s: phase_times(rec),
        bound_violation_max: violation_max,
        non_finite_references: non_finite,
        level1_residual_p99: uam_stats::quantile_of(
            rec.status
                .iter()
                .filter(|s| s.msg.published != 0 && s.msg.level_count > 0)
                .map(|s| s.msg.residual_norm[0])
                .collect(),
            0.99,
        ),
        joint_range_rad: joint_ranges(rec, airframe),
        messages_by_topic: messages_by_topic(rec),
        faults: faults.faults,
        restarts: info.restarts.clone(),
        cpu_percent: info
            .cpu
            .as_ref()
            .map(|c| c.percent.clone())
            .unwrap_or_default(),
        cpu_percent_stack: info.cpu.as_ref().map_or(0.0, |c| c.stack_percent),
        cpu_percent_all: info.cpu.as_ref().map_or(0.0, |c| c.all_percent),
        scheduler: info
            .cpu
            .as_ref()
            .map(|c| c.scheduler.clone())
            .unwrap_or_default(),
        cpu_window_s: info.cpu.as_ref().map_or(0.0, |c| c.window_s),
        object_dropped: last_truth.is_some_and(|t| t.object_dropped != 0),
        object_final_position_m: last_truth.map(|t| t.target_position_w_m),
        unsafe_commands: faults.unsafe_commands,
        reengaged_without_pilot: faults.reengaged_without_pilot,
    }
}

/// Lower and upper bounds of the body reference (vx, vy, vz, yaw rate).
fn body_bounds(a: &Airframe) -> [[f64; 2]; 4] {
    let v = a.body.velocity_mps;
    [v[0], v[1], v[2], a.body.yaw_rate_radps]
}

/// The references of one topic: one row per message (its stamp and its
/// components), with the name and the bounds of each component.
struct RefRows {
    /// `body` or `joint`.
    topic: &'static str,
    /// Component names (`vx`, …, `q1`, …).
    names: Vec<String>,
    /// `(stamp_ns, components)` per message, in order of reception.
    rows: Vec<(u64, Vec<f64>)>,
    /// `[lower, upper]` per component.
    bounds: Vec<[f64; 2]>,
}

/// The body and joint reference components of the recording, one row per
/// message, each with the bounds of its components.
fn reference_rows(rec: &Recording, a: &Airframe) -> [RefRows; 2] {
    let body = rec
        .body_ref
        .iter()
        .map(|r| {
            let v = r.msg.velocity_w_mps;
            (
                r.msg.header.stamp_ns,
                vec![v[0], v[1], v[2], r.msg.yaw_rate_radps],
            )
        })
        .collect();
    let joint_bounds: Vec<[f64; 2]> = a.arm.joints.iter().map(|j| j.velocity_radps).collect();
    let joints = rec
        .joint_ref
        .iter()
        .map(|r| {
            let n = (r.msg.count as usize)
                .min(joint_bounds.len())
                .min(r.msg.qdot_radps.len());
            (r.msg.header.stamp_ns, r.msg.qdot_radps[..n].to_vec())
        })
        .collect();
    [
        RefRows {
            topic: "body",
            names: ["vx", "vy", "vz", "yaw rate"].map(String::from).to_vec(),
            rows: body,
            bounds: body_bounds(a).to_vec(),
        },
        RefRows {
            topic: "joint",
            names: a.arm.joints.iter().map(|j| j.name.clone()).collect(),
            rows: joints,
            bounds: joint_bounds,
        },
    ]
}

/// A published reference component outside its bound by more than
/// [`BOUND_TOL`], or not finite.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Violation {
    /// Stamp of the reference, ns (sim time in SITL).
    pub stamp_ns: u64,
    /// `body` or `joint`.
    pub topic: &'static str,
    /// The component's name.
    pub component: String,
    /// Its value.
    pub value: f64,
    /// Its `[lower, upper]` bound.
    pub bounds: [f64; 2],
}

impl Violation {
    /// How far the value is beyond its bound (infinite when not finite).
    pub fn excess(&self) -> f64 {
        let [lo, hi] = self.bounds;
        if self.value.is_finite() {
            (lo - self.value).max(self.value - hi)
        } else {
            f64::INFINITY
        }
    }
}

/// Every published reference component outside its bound: the body
/// references first, then the joint references, each in order of reception.
pub(crate) fn reference_violations(rec: &Recording, a: &Airframe) -> Vec<Violation> {
    let mut out = Vec::new();
    for rr in reference_rows(rec, a) {
        for (stamp_ns, row) in &rr.rows {
            for (i, (v, [lo, hi])) in row.iter().zip(rr.bounds.iter()).enumerate() {
                if v.is_finite() && (lo - v).max(v - hi) <= BOUND_TOL {
                    continue;
                }
                out.push(Violation {
                    stamp_ns: *stamp_ns,
                    topic: rr.topic,
                    component: rr.names.get(i).cloned().unwrap_or_else(|| format!("#{i}")),
                    value: *v,
                    bounds: [*lo, *hi],
                });
            }
        }
    }
    out
}

/// Violations (count, largest finite excess, non-finite values) over every
/// published reference.
fn bound_violations(rec: &Recording, a: &Airframe) -> (u64, f64, u64) {
    let all = reference_violations(rec, a);
    let non_finite = all.iter().filter(|v| !v.value.is_finite()).count() as u64;
    let max = all
        .iter()
        .map(Violation::excess)
        .filter(|e| e.is_finite())
        .fold(0.0f64, f64::max);
    (all.len() as u64, max, non_finite)
}

/// Flips of a component from one bound to the opposite one between
/// consecutive messages (components with a non-empty bound interval only).
fn chatter_flips(rec: &Recording, a: &Airframe) -> u64 {
    let mut flips = 0;
    for rr in reference_rows(rec, a) {
        for pair in rr.rows.windows(2) {
            let (prev, cur) = (&pair[0].1, &pair[1].1);
            for ((p, c), [lo, hi]) in prev.iter().zip(cur.iter()).zip(rr.bounds.iter()) {
                if hi - lo <= 2.0 * BOUND_TOL {
                    continue;
                }
                let at_lo = |x: f64| (x - lo).abs() <= BOUND_TOL;
                let at_hi = |x: f64| (x - hi).abs() <= BOUND_TOL;
                if (at_lo(*p) && at_hi(*c)) || (at_hi(*p) && at_lo(*c)) {
                    flips += 1;
                }
            }
        }
    }
    flips
}

/// Stamp of the first joint state for which `f` holds, s.
fn first_joint_state(rec: &Recording, f: impl Fn(&uam_msgs::JointState) -> bool) -> Option<f64> {
    rec.joint_state
        .iter()
        .find(|r| f(&r.msg))
        .map(|r| r.msg.header.stamp_ns as f64 * 1e-9)
}

/// Largest distance of a measured joint angle beyond its limit.
fn joint_limit_excess(rec: &Recording, a: &Airframe) -> f64 {
    let mut max = 0.0f64;
    for r in &rec.joint_state {
        let n = (r.msg.count as usize)
            .min(a.arm.joints.len())
            .min(r.msg.q_rad.len());
        for (q, j) in r.msg.q_rad[..n].iter().zip(&a.arm.joints) {
            let [lo, hi] = j.limit_rad;
            max = max.max(lo - q).max(q - hi);
        }
    }
    max
}

/// `[min, max]` of every measured joint angle, by joint name.
fn joint_ranges(rec: &Recording, a: &Airframe) -> BTreeMap<String, [f64; 2]> {
    let mut out = BTreeMap::new();
    for (i, j) in a.arm.joints.iter().enumerate() {
        let qs = rec
            .joint_state
            .iter()
            .filter(|r| (r.msg.count as usize) > i && i < r.msg.q_rad.len())
            .map(|r| r.msg.q_rad[i])
            .filter(|q| q.is_finite());
        let range = qs.fold(None, |acc: Option<[f64; 2]>, q| {
            Some(acc.map_or([q, q], |[lo, hi]| [lo.min(q), hi.max(q)]))
        });
        if let Some(r) = range {
            out.insert(j.name.clone(), r);
        }
    }
    out
}

/// The true CoG shift at the first truth sample at or after `start_s` (sim time).
fn cog_shift_at(rec: &Recording, start_s: f64) -> Option<f64> {
    let start_ns = (start_s.max(0.0) * 1e9).round() as u64;
    rec.truth
        .iter()
        .find(|r| r.msg.header.stamp_ns >= start_ns)
        .map(|r| r.msg.cog_shift_m)
}

/// CoG shift over the `sim/truth` samples from `start_s` to `end_ns`.
fn cog_shift_between(rec: &Recording, start_s: f64, end_ns: u64) -> Quantiles {
    let start_ns = (start_s.max(0.0) * 1e9).round() as u64;
    quantiles(
        rec.truth
            .iter()
            .filter(|r| (start_ns..=end_ns).contains(&r.msg.header.stamp_ns))
            .map(|r| r.msg.cog_shift_m)
            .collect(),
    )
}

/// Sim time each phase was first reported.
fn phase_times(rec: &Recording) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    for r in &rec.status {
        let name = Phase::from_u64(r.msg.phase).name().to_string();
        out.entry(name)
            .or_insert(r.msg.header.stamp_ns as f64 * 1e-9);
    }
    out
}

/// Forward sequence gaps of one publisher's messages, in reception order.
fn seq_gaps<'a>(seqs: impl Iterator<Item = &'a uam_msgs::Header>) -> u64 {
    let mut prev: Option<u64> = None;
    let mut lost = 0;
    for h in seqs {
        if let Some(p) = prev
            && h.seq > p
        {
            lost += h.seq - p - 1;
        }
        prev = Some(h.seq);
    }
    lost
}

fn headers<T: Message>(v: &[Rec<T>]) -> impl Iterator<Item = &uam_msgs::Header> {
    v.iter().map(|r| r.msg.header())
}

/// Sequence gaps over the recorded topics: (total, by topic with a gap).
/// `sim/clock` is sampled (readers poll it), so its gaps are no losses.
fn messages_lost(rec: &Recording) -> (u64, BTreeMap<String, u64>) {
    struct Gaps(Vec<(String, u64)>);
    impl<'a> Visit<'a> for Gaps {
        fn topic<T: Message + Serialize + uam_record::JsonSchema>(
            &mut self,
            name: &str,
            recs: &'a [Rec<T>],
        ) {
            let sampled = name == topics::SIM_CLOCK.name();
            let own_sequences = name == topics::TRACE_HOPS.name();
            if !sampled && !own_sequences {
                self.0.push((name.to_string(), seq_gaps(headers(recs))));
            }
        }
    }
    let mut by = Gaps(Vec::new());
    rec.visit(&mut by);
    let mut by = by.0;
    // Two sinks publish on trace/hops, each with its own sequence.
    let sinks: std::collections::BTreeSet<u64> = rec.hops.iter().map(|r| r.msg.sink).collect();
    let hop_gaps = sinks
        .iter()
        .map(|s| {
            seq_gaps(
                rec.hops
                    .iter()
                    .filter(|r| r.msg.sink == *s)
                    .map(|r| &r.msg.header),
            )
        })
        .sum();
    by.push((topics::TRACE_HOPS.name().into(), hop_gaps));
    let total = by.iter().map(|(_, n)| n).sum();
    (total, by.into_iter().filter(|(_, n)| *n > 0).collect())
}

/// Message counts by topic.
fn messages_by_topic(rec: &Recording) -> BTreeMap<String, u64> {
    struct Counts(BTreeMap<String, u64>);
    impl<'a> Visit<'a> for Counts {
        fn topic<T: Message + Serialize + uam_record::JsonSchema>(
            &mut self,
            name: &str,
            recs: &'a [Rec<T>],
        ) {
            self.0.insert(name.to_string(), recs.len() as u64);
        }
    }
    let mut c = Counts(BTreeMap::new());
    rec.visit(&mut c);
    c.0
}

fn quantiles(v: Vec<f64>) -> Quantiles {
    let mut finite: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    let s = uam_stats::Summary::of(&mut finite);
    Quantiles {
        p50: s.p50,
        p99: s.p99,
        max: s.max.max(0.0),
        count: s.count as u64,
    }
}

/// An HDR histogram of nanosecond durations, reported in µs.
struct Hist(Option<Histogram<u64>>);

impl Hist {
    fn new() -> Self {
        Hist(Histogram::new(3).ok())
    }
    fn record_ns(&mut self, ns: u64) {
        if let Some(h) = &mut self.0 {
            // The histogram resizes itself; a failure only loses the sample.
            let _ = h.record(ns);
        }
    }
    fn latency(&self) -> Latency {
        match &self.0 {
            Some(h) if !h.is_empty() => {
                let us = |ns: u64| ns as f64 / 1000.0;
                Latency {
                    p50: us(h.value_at_quantile(0.5)),
                    p99: us(h.value_at_quantile(0.99)),
                    p999: us(h.value_at_quantile(0.999)),
                    max: us(h.max()),
                    count: h.len(),
                }
            }
            _ => Latency::default(),
        }
    }
}

struct HopLatencies {
    per_hop: BTreeMap<String, Latency>,
    end_to_end: Latency,
    by_sink: BTreeMap<String, Latency>,
}

fn node_name(id: u64) -> String {
    NodeId::from_u64(id).map_or_else(|| format!("node{id}"), |n| n.name().to_string())
}

/// Hop latencies of the sinks' traces. The two sinks share the hops before
/// them (and a sink may report one reference more than once): every
/// distinct hop sample counts once.
fn hop_latencies(rec: &Recording) -> HopLatencies {
    let mut per: BTreeMap<String, Hist> = BTreeMap::new();
    let mut e2e = Hist::new();
    let mut by_sink: BTreeMap<String, Hist> = BTreeMap::new();
    let mut seen: HashSet<(u64, u64, u64, u64, u64, u64)> = HashSet::new();
    let mut seen_e2e: HashSet<(u64, u64, u64)> = HashSet::new();
    for r in &rec.hops {
        let tr = &r.msg.header.trace;
        let hops = tr.hops();
        for (i, h) in hops.iter().enumerate() {
            let key = (
                tr.trace_id,
                tr.origin_ns,
                i as u64,
                h.node_id,
                h.recv_ns,
                h.send_ns,
            );
            if !seen.insert(key) {
                continue;
            }
            let name = node_name(h.node_id);
            if i > 0 {
                let prev = &hops[i - 1];
                per.entry(format!("{}->{}", node_name(prev.node_id), name))
                    .or_insert_with(Hist::new)
                    .record_ns(h.recv_ns.saturating_sub(prev.send_ns));
            }
            per.entry(name)
                .or_insert_with(Hist::new)
                .record_ns(h.send_ns.saturating_sub(h.recv_ns));
        }
        if let Some(last) = hops.last()
            && seen_e2e.insert((tr.trace_id, r.msg.sink, last.send_ns))
        {
            let ns = last.send_ns.saturating_sub(tr.origin_ns);
            e2e.record_ns(ns);
            by_sink
                .entry(node_name(r.msg.sink))
                .or_insert_with(Hist::new)
                .record_ns(ns);
        }
    }
    HopLatencies {
        per_hop: per.into_iter().map(|(k, h)| (k, h.latency())).collect(),
        end_to_end: e2e.latency(),
        by_sink: by_sink.into_iter().map(|(k, h)| (k, h.latency())).collect(),
    }
}

#[cfg(test)]
mod tests;
