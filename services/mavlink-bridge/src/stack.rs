//! Conversions between the bridge core and the stack's messages: references
//! in, `autopilot/state`, `trace/hops` and the health numbers out.

use uam_kinematics::frames::quat_to_rpy;
use uam_mavlink_link::mavlink::dialects::common::MavLandedState;
use uam_mavlink_link::{LinkStats, Px4Mode, VelocitySetpoint};
use uam_msgs::LandedState;
use uam_msgs::{AutopilotState, BodyVelocityRef, FlightMode, Header, HopTrace, NodeId, Trace};
use uam_msgs::{Hop, ServiceState, counters};

use crate::bridge::{AutopilotView, BridgeStatus};
use crate::engagement::EngagementState;
use crate::setpoint::{Checked, Reference, SetpointSource};

/// The core's reference of a `plan/body_velocity` message (sample time and ENU velocity).
pub fn reference_of(msg: &BodyVelocityRef) -> Reference {
    Reference {
        stamp_ns: msg.header.stamp_ns,
        setpoint: VelocitySetpoint {
            velocity_enu_mps: msg.velocity_w_mps,
            yaw_rate_radps: msg.yaw_rate_radps,
        },
    }
}

/// The external-vision sample of a `mocap/body` message.
pub fn body_sample_of(msg: &uam_msgs::MocapPose) -> crate::vision::BodySample {
    crate::vision::BodySample {
        stamp_ns: msg.header.stamp_ns,
        position_enu_m: msg.position_w_m,
        rpy_rad: msg.rpy_rad,
        tracked: msg.tracked != 0,
    }
}

/// The stack's flight mode of a PX4 mode: MANUAL, STABILIZED, ACRO and ALTCTL
/// are `Manual`; POSCTL `Position`; AUTO.LOITER `Hold`; OFFBOARD `Offboard`;
/// AUTO.LAND `Land`; every other mode `Unknown`.
pub fn flight_mode(mode: Px4Mode) -> FlightMode {
    match mode {
        Px4Mode::Manual | Px4Mode::Stabilized | Px4Mode::Acro | Px4Mode::Altitude => {
            FlightMode::Manual
        }
        Px4Mode::Position => FlightMode::Position,
        Px4Mode::AutoLoiter => FlightMode::Hold,
        Px4Mode::Offboard => FlightMode::Offboard,
        Px4Mode::AutoLand => FlightMode::Land,
        _ => FlightMode::Unknown,
    }
}

/// The stack's landed state of EXTENDED_SYS_STATE's `landed_state` (the
/// same numbers as MAVLink's `MAV_LANDED_STATE`).
pub fn landed_state(l: MavLandedState) -> LandedState {
    match l {
        MavLandedState::MAV_LANDED_STATE_ON_GROUND => LandedState::OnGround,
        MavLandedState::MAV_LANDED_STATE_IN_AIR => LandedState::InAir,
        MavLandedState::MAV_LANDED_STATE_TAKEOFF => LandedState::Takeoff,
        MavLandedState::MAV_LANDED_STATE_LANDING => LandedState::Landing,
        _ => LandedState::Unknown,
    }
}

/// `autopilot/state` from what the bridge knows, at `now_ns`.
///
/// Position and velocity come from the newer of LOCAL_POSITION_NED and
/// ODOMETRY, attitude and body rates from the newer of ATTITUDE(_QUATERNION)
/// and ODOMETRY. `position_valid` / `attitude_valid` are 1 when such a sample
/// exists and is not older than `fresh_ns`; `heartbeat_ok` is 1 while the
/// heartbeat is not lost. `stamp_ns` is the reception time of the newest
/// position or attitude sample (of the heartbeat when there is neither), so
/// that a reader's staleness check sees the age of the data. The armed flag
/// and the landed state carry their own reception times
/// (`heartbeat_rx_ns`: the last HEARTBEAT's, which no other message
/// refreshes; `landed_rx_ns`: the last EXTENDED_SYS_STATE's), 0 before the
/// first. `None` before anything was received.
pub fn autopilot_state(view: &AutopilotView, now_ns: u64, fresh_ns: u64) -> Option<AutopilotState> {
    let mut s = AutopilotState::default();
    let fresh = |rx_ns: u64| u64::from(now_ns.saturating_sub(rx_ns) <= fresh_ns);
    let odo = view.odometry;
    let lp = view.local_position;
    let pos_rx = match (lp, odo) {
        (Some(p), o) if o.is_none_or(|o| p.rx_ns >= o.rx_ns) => {
            s.position_w_m = p.value.position_enu_m;
            s.velocity_w_mps = p.value.velocity_enu_mps;
            Some(p.rx_ns)
        }
        (_, Some(o)) => {
            s.position_w_m = o.value.position_enu_m;
            s.velocity_w_mps = o.value.velocity_enu_mps;
            Some(o.rx_ns)
        }
        _ => None,
    };
    let att_rx = match (view.attitude, odo) {
        (Some(a), o) if o.is_none_or(|o| a.rx_ns >= o.rx_ns) => {
            s.rpy_rad = a.value.rpy_rad;
            s.angular_velocity_b_radps = a.value.body_rates_flu_radps;
            Some(a.rx_ns)
        }
        (_, Some(o)) => {
            s.rpy_rad = quat_to_rpy(o.value.quat_wxyz);
            s.angular_velocity_b_radps = o.value.body_rates_flu_radps;
            Some(o.rx_ns)
        }
        _ => None,
    };
    s.position_valid = pos_rx.map_or(0, fresh);
    s.attitude_valid = att_rx.map_or(0, fresh);
    if let Some(hb) = view.heartbeat {
        s.armed = u64::from(hb.value.armed);
        s.mode = flight_mode(hb.value.mode) as u64;
        s.custom_mode = u64::from(hb.value.custom_mode);
    }
    s.heartbeat_ok = u64::from(view.heartbeat.is_some() && !view.lost);
    s.heartbeat_rx_ns = view.heartbeat_rx_ns.unwrap_or(0);
    if let Some(l) = view.landed {
        s.landed_state = landed_state(l.value) as u64;
        s.landed_rx_ns = l.rx_ns;
    }
    let stamp = pos_rx.max(att_rx).or(view.heartbeat.map(|h| h.rx_ns))?;
    s.header.stamp_ns = stamp;
    Some(s)
}

/// Decides when `autopilot/state` has something new: a new heartbeat,
/// position, attitude, odometry or landed-state sample, or a change of the
/// lost flag.
#[derive(Debug, Clone, Default)]
pub struct StateChange {
    last: Option<[u64; 6]>,
}

impl StateChange {
    /// True when the view differs from the one last reported `true` for.
    pub fn changed(&mut self, view: &AutopilotView) -> bool {
        let rx = |t: Option<u64>| t.map_or(0, |t| t.saturating_add(1));
        let key = [
            rx(view.heartbeat.map(|h| h.rx_ns)),
            rx(view.local_position.map(|p| p.rx_ns)),
            rx(view.attitude.map(|a| a.rx_ns)),
            rx(view.odometry.map(|o| o.rx_ns)),
            rx(view.landed.map(|l| l.rx_ns)),
            u64::from(view.lost),
        ];
        if key[..4] == [0; 4] || self.last == Some(key) {
            return false;
        }
        self.last = Some(key);
        true
    }
}

#[derive(Debug, Clone, Copy)]
struct Pending {
    stamp_ns: u64,
    seq: u64,
    trace: Trace,
    recv_ns: u64,
    traced: bool,
}

/// Builds the `trace/hops` record of each forwarded reference: the
/// reference's trace with the bridge's hop appended (received when the
/// reference was taken from shared memory, sent when the UDP send returned).
///
/// One record per reference, at its first send: a reference repeated at the
/// setpoint period, and hover setpoints, get none (their latency is not that
/// of a sample going through the stack).
#[derive(Debug, Clone, Default)]
pub struct HopTracer {
    pending: Option<Pending>,
}

impl HopTracer {
    /// A reference handed to the core, with what the core made of it and
    /// its monotonic receive time. Follows the core's rule: a valid reference
    /// not older (by sample time) than the last one replaces it.
    ///
    /// A reference the core dropped (non-finite, or stamped in the future)
    /// is ignored, so a future stamp never holds back the later, correct ones.
    pub fn on_reference(&mut self, msg: &BodyVelocityRef, recv_ns: u64, checked: &Checked) {
        if matches!(checked, Checked::Rejected | Checked::Future { .. }) {
            return;
        }
        let stamp_ns = msg.header.stamp_ns;
        if self.pending.is_some_and(|p| stamp_ns < p.stamp_ns) {
            return;
        }
        self.pending = Some(Pending {
            stamp_ns,
            seq: msg.header.seq,
            trace: msg.header.trace,
            recv_ns,
            traced: false,
        });
    }

    /// A setpoint left at monotonic `wire_ns` (right after the send
    /// returned); the record to publish, if this is a reference's first send.
    pub fn on_sent(&mut self, source: SetpointSource, wire_ns: u64) -> Option<HopTrace> {
        let SetpointSource::Reference { stamp_ns } = source else {
            return None;
        };
        let p = self.pending.as_mut()?;
        if p.traced || p.stamp_ns != stamp_ns {
            return None;
        }
        p.traced = true;
        let mut trace = p.trace;
        trace.push(Hop {
            node_id: NodeId::MavlinkBridge as u64,
            recv_ns: p.recv_ns,
            send_ns: wire_ns,
        });
        Some(HopTrace {
            header: Header {
                seq: 0,
                stamp_ns: p.stamp_ns,
                trace,
            },
            sink: NodeId::MavlinkBridge as u64,
            wire_ns,
            ref_seq: p.seq,
        })
    }
}

/// Bit of [`health_flags`]: the autopilot's heartbeat is lost.
pub const FLAG_AUTOPILOT_LOST: u64 = 1 << 8;
/// Bit of [`health_flags`]: setpoints are being streamed.
pub const FLAG_STREAMING: u64 = 1 << 9;
/// Bit of [`health_flags`]: references stamped in the future were dropped.
pub const FLAG_FUTURE_REFERENCES: u64 = 1 << 10;
/// Bit of [`health_flags`]: an override is latched (bench keys on).
pub const FLAG_OVERRIDE_LATCHED: u64 = 1 << 11;

/// Health flags: bits 0–7 the engagement code ([`EngagementState::code`]),
/// then [`FLAG_AUTOPILOT_LOST`], [`FLAG_STREAMING`],
/// [`FLAG_FUTURE_REFERENCES`] and [`FLAG_OVERRIDE_LATCHED`].
pub fn health_flags(status: &BridgeStatus) -> u64 {
    let mut f = u64::from(status.state.code());
    if status.autopilot_lost {
        f |= FLAG_AUTOPILOT_LOST;
    }
    if status.streaming {
        f |= FLAG_STREAMING;
    }
    if status.stats.future > 0 {
        f |= FLAG_FUTURE_REFERENCES;
    }
    if status.override_latched {
        f |= FLAG_OVERRIDE_LATCHED;
    }
    f
}

/// Health state: `Ok` when engaged with a live autopilot, `Degraded` otherwise.
pub fn health_state(status: &BridgeStatus) -> ServiceState {
    if status.autopilot_lost || status.state != EngagementState::Engaged {
        ServiceState::Degraded
    } else {
        ServiceState::Ok
    }
}

/// Health counters ([`counters::MavlinkBridge`]): `send_errors` also
/// counts the received messages dropped on a full queue (`queue_overflows`).
pub fn health_counters(
    status: &BridgeStatus,
    link: &LinkStats,
    acks: u64,
    queue_overflows: u64,
) -> counters::MavlinkBridge {
    counters::MavlinkBridge {
        garbage_datagrams: link.rx_garbage_datagrams,
        dropped_frames: link.rx_bad_signature + link.rx_parse_errors,
        forwarded: status.stats.forwarded,
        hover: status.stats.hover,
        rejected: status.stats.rejected + status.stats.future,
        clamped: status.stats.clamped,
        acks,
        send_errors: link.tx_errors + queue_overflows,
    }
}

/// Health detail: the engagement state's name, `autopilot-lost` when so,
/// and `port=<n>` with the local UDP port of the link (where the autopilot's
/// datagrams arrive), e.g. `engaged port=40112`.
pub fn health_detail(status: &BridgeStatus, local_port: Option<u16>) -> String {
    let mut d = status.state.name().to_owned();
    if status.autopilot_lost {
        d.push_str(" autopilot-lost");
    }
    if status.override_latched {
        d.push_str(" override-latched");
    }
    if status.stats.future > 0 {
        d.push_str(&format!(" future-refs={}", status.stats.future));
    }
    if let Some(p) = local_port {
        d.push_str(&format!(" port={p}"));
    }
    d
}
