//! The bridge core: references and autopilot messages in, actions out.

use uam_mavlink_link::mavlink::dialects::common::{MavCmd, MavMessage, MavResult, MavState};
use uam_mavlink_link::messages::{
    interval_us_of_rate, onboard_heartbeat_with, set_message_interval, velocity_setpoint,
};
use uam_mavlink_link::px4::Px4Mode;
use uam_mavlink_link::telemetry::{
    Attitude, CommandAck, CurrentMode, Heartbeat, LocalPosition, Odometry, Telemetry,
    parse_telemetry,
};
use uam_mavlink_link::{MavHeader, VelocitySetpoint};
use uam_msgs::stamp::{self, Stamp};

use crate::BridgeError;
use crate::config::BridgeConfig;
use crate::engagement::{Engagement, EngagementConfig, EngagementState, EngagementStats};
use crate::setpoint::{Checked, Decision, Reference, SetpointSource, check_reference, decide};

/// Something to send to the autopilot, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// A heartbeat or a command.
    Send(MavMessage),
    /// A SET_POSITION_TARGET_LOCAL_NED; after sending it, a sink reports its hop.
    SendSetpoint {
        /// The message.
        msg: MavMessage,
        /// The setpoint it carries (ENU).
        setpoint: VelocitySetpoint,
        /// A forwarded reference, or hover.
        source: SetpointSource,
    },
}

impl Action {
    /// The message to send.
    pub fn message(&self) -> &MavMessage {
        match self {
            Self::Send(m) | Self::SendSetpoint { msg: m, .. } => m,
        }
    }
}

/// A value with the time it was received, ns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped<T> {
    /// When it arrived, ns (bridge clock).
    pub rx_ns: u64,
    /// The value.
    pub value: T,
}

/// What the bridge knows about the autopilot (ENU/FLU), for `autopilot/state`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AutopilotView {
    /// The last autopilot heartbeat.
    pub heartbeat: Option<Stamped<Heartbeat>>,
    /// No heartbeat for longer than the configured timeout (or never one).
    pub lost: bool,
    /// Last LOCAL_POSITION_NED.
    pub local_position: Option<Stamped<LocalPosition>>,
    /// Last ATTITUDE or ATTITUDE_QUATERNION.
    pub attitude: Option<Stamped<Attitude>>,
    /// Last ODOMETRY.
    pub odometry: Option<Stamped<Odometry>>,
    /// When the last HEARTBEAT itself arrived: CURRENT_MODE and accepted
    /// commands refresh `heartbeat` (its mode, or armed), never this.
    pub heartbeat_rx_ns: Option<u64>,
    /// Last EXTENDED_SYS_STATE's landed state.
    pub landed: Option<Stamped<uam_mavlink_link::mavlink::dialects::common::MavLandedState>>,
}

/// Counters of the bridge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BridgeStats {
    /// References accepted unchanged.
    pub references: u64,
    /// References clamped to the bounds.
    pub clamped: u64,
    /// References rejected (non-finite).
    pub rejected: u64,
    /// References stamped in the future beyond the margin, dropped.
    pub future: u64,
    /// COMMAND_ACKs not addressed to this stack, ignored.
    pub foreign_acks: u64,
    /// Setpoints forwarding a fresh reference.
    pub forwarded: u64,
    /// Zero-velocity (hover) setpoints.
    pub hover: u64,
    /// Heartbeats sent.
    pub heartbeats: u64,
    /// Messages from systems or components other than the autopilot, ignored.
    pub foreign: u64,
    /// Times the autopilot heartbeat was lost.
    pub autopilot_lost: u64,
    /// SET_MESSAGE_INTERVAL requests sent.
    pub stream_requests: u64,
    /// Fresh references not forwarded (zero velocity sent instead) because
    /// the autopilot was not armed in OFFBOARD, or not seen.
    pub gated: u64,
    /// CURRENT_MODE messages taken (mode changes seen between heartbeats).
    pub mode_updates: u64,
}

/// Everything the health topic needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BridgeStatus {
    /// Engagement state.
    pub state: EngagementState,
    /// Setpoints are being streamed.
    pub streaming: bool,
    /// The autopilot's heartbeat is lost.
    pub autopilot_lost: bool,
    /// Age of the last valid reference by its sample time, ns (`None`: none yet).
    pub reference_age_ns: Option<u64>,
    /// Bridge counters.
    pub stats: BridgeStats,
    /// Engagement counters.
    pub engagement: EngagementStats,
    /// Bench only: an override is latched (no mode or arm command goes out).
    pub override_latched: bool,
}

#[derive(Debug, Clone, Copy)]
struct StreamRequests {
    next: usize,
    attempts: u32,
    retry_at_ns: u64,
}

/// The bridge core. Call [`Bridge::on_reference`] and [`Bridge::on_message`]
/// as inputs arrive and [`Bridge::poll`] at least every setpoint period (see
/// [`Bridge::next_deadline_ns`]); send the returned actions in order.
#[derive(Debug, Clone)]
pub struct Bridge {
    config: BridgeConfig,
    start_ns: Option<u64>,
    last_ref: Option<Reference>,
    unsent_ref: bool,
    last_sent_forwarded: bool,
    streaming: bool,
    last_setpoint_ns: Option<u64>,
    next_heartbeat_ns: u64,
    engagement: Engagement,
    autopilot: AutopilotView,
    streams: Option<StreamRequests>,
    system_status: MavState,
    stats: BridgeStats,
}

impl Bridge {
    /// A bridge with validated settings.
    pub fn new(config: BridgeConfig) -> Result<Self, BridgeError> {
        config.validate()?;
        let engagement = Engagement::new(EngagementConfig {
            target: config.target,
            request_offboard: config.request_offboard,
            request_arm: config.request_arm,
            prestream_ns: config.prestream_ns,
            command_timeout_ns: config.command_timeout_ns,
            retry_interval_ns: config.retry_interval_ns,
        });
        Ok(Self {
            config,
            start_ns: None,
            last_ref: None,
            unsent_ref: false,
            last_sent_forwarded: false,
            streaming: false,
            last_setpoint_ns: None,
            next_heartbeat_ns: 0,
            engagement,
            autopilot: AutopilotView {
                lost: true,
                ..AutopilotView::default()
            },
            streams: None,
            system_status: MavState::MAV_STATE_ACTIVE,
            stats: BridgeStats::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &BridgeConfig {
        &self.config
    }

    /// Engagement state.
    pub fn state(&self) -> EngagementState {
        self.engagement.state()
    }

    /// The autopilot as last seen.
    pub fn autopilot(&self) -> &AutopilotView {
        &self.autopilot
    }

    /// Status for the health topic.
    pub fn status(&self, now_ns: u64) -> BridgeStatus {
        BridgeStatus {
            state: self.engagement.state(),
            streaming: self.streaming,
            autopilot_lost: self.autopilot.lost,
            reference_age_ns: self.last_ref.map(|r| now_ns.saturating_sub(r.stamp_ns)),
            stats: self.stats,
            engagement: self.engagement.stats(),
            override_latched: self.engagement.override_reason().is_some(),
        }
    }

    /// The `system_status` of the bridge's own HEARTBEAT from now on
    /// (`MAV_STATE_CRITICAL` while part of the stack is down, see
    /// [`crate::stack_health`]).
    pub fn set_system_status(&mut self, status: MavState) {
        self.system_status = status;
    }

    /// The latched override's reason (bench only), if one is latched.
    pub fn override_reason(&self) -> Option<&str> {
        self.engagement.override_reason()
    }

    /// An override latched in an earlier run (from its file); ignored
    /// unless `request_offboard` is on.
    pub fn restore_override(&mut self, reason: String) {
        self.engagement.restore_override(reason);
    }

    /// The reason of an override latched since the last call: persist it.
    pub fn take_new_override(&mut self) -> Option<String> {
        self.engagement.take_new_override()
    }

    /// An operator cleared the override.
    pub fn clear_override(&mut self, now_ns: u64) {
        self.engagement.clear_override(now_ns);
    }

    fn start(&mut self, now_ns: u64) -> u64 {
        *self.start_ns.get_or_insert(now_ns)
    }

    /// A planner reference. One stamped in the future (beyond
    /// [`uam_msgs::stamp::FUTURE_MARGIN_NS`]) and non-finite ones are dropped
    /// and counted, the rest clamped to the bounds; returns what was done. A
    /// fresh one is forwarded at the next poll. A dropped reference never
    /// becomes the last reference, so it cannot hold back later ones.
    pub fn on_reference(&mut self, now_ns: u64, reference: Reference) -> Checked {
        self.start(now_ns);
        if let Stamp::Future { ahead_ns } =
            stamp::check(reference.stamp_ns, now_ns, self.config.stale_after_ns)
        {
            self.stats.future += 1;
            return Checked::Future { ahead_ns };
        }
        let checked = check_reference(reference, &self.config.limits);
        match checked {
            Checked::Accepted(r) | Checked::Clamped(r) => {
                if matches!(checked, Checked::Clamped(_)) {
                    self.stats.clamped += 1;
                } else {
                    self.stats.references += 1;
                }
                // Out-of-order samples do not replace a newer one.
                if self.last_ref.is_none_or(|l| r.stamp_ns >= l.stamp_ns) {
                    self.last_ref = Some(r);
                    self.unsent_ref = true;
                }
            }
            Checked::Rejected => self.stats.rejected += 1,
            Checked::Future { .. } => {}
        }
        checked
    }

    /// A message from the link. Only the target autopilot's messages count.
    pub fn on_message(&mut self, now_ns: u64, header: &MavHeader, msg: &MavMessage) {
        self.start(now_ns);
        let target = self.config.target;
        if header.system_id != u32::from(target.system) || header.component_id != target.component {
            self.stats.foreign += 1;
            return;
        }
        let rx_ns = now_ns;
        match parse_telemetry(msg) {
            Some(Telemetry::Heartbeat(hb)) if hb.is_autopilot() => {
                if self.autopilot.lost || self.autopilot.heartbeat.is_none() {
                    // (Re)connected: ask for the telemetry streams.
                    self.streams = Some(StreamRequests {
                        next: 0,
                        attempts: 0,
                        retry_at_ns: now_ns,
                    });
                }
                self.autopilot.heartbeat = Some(Stamped { rx_ns, value: hb });
                self.autopilot.heartbeat_rx_ns = Some(rx_ns);
                self.autopilot.lost = false;
                self.engagement.on_heartbeat(now_ns, &hb);
            }
            Some(Telemetry::LocalPosition(p)) => {
                self.autopilot.local_position = Some(Stamped { rx_ns, value: p })
            }
            Some(Telemetry::Attitude(a)) => {
                self.autopilot.attitude = Some(Stamped { rx_ns, value: a })
            }
            Some(Telemetry::Odometry(o)) => {
                self.autopilot.odometry = Some(Stamped { rx_ns, value: o })
            }
            Some(Telemetry::CommandAck(ack)) => self.on_ack(now_ns, &ack),
            Some(Telemetry::CurrentMode(c)) => self.on_current_mode(now_ns, &c),
            Some(Telemetry::LandedState(l)) => {
                self.autopilot.landed = Some(Stamped { rx_ns, value: l })
            }
            _ => {}
        }
    }

    /// A CURRENT_MODE: the mode as of now, between the 1 Hz heartbeats
    /// (whose rate PX4 does not let a companion change). It updates the
    /// last heartbeat's mode; the armed flag still comes from heartbeats.
    /// Before the first heartbeat it is not taken: only a heartbeat says
    /// that the sender is an autopilot and whether it is armed.
    fn on_current_mode(&mut self, now_ns: u64, c: &CurrentMode) {
        let Some(hb) = &mut self.autopilot.heartbeat else {
            return;
        };
        self.stats.mode_updates += 1;
        hb.value.mode = c.mode;
        hb.value.custom_mode = c.custom_mode;
        hb.value.custom_mode_enabled = true;
        hb.rx_ns = now_ns;
        let hb = hb.value;
        self.engagement.on_heartbeat(now_ns, &hb);
    }

    /// Whether the autopilot, as last seen, is armed in OFFBOARD: only then
    /// does a planner reference reach the wire; otherwise zero velocity goes
    /// out (PX4 ignores offboard setpoints outside OFFBOARD, but a setpoint
    /// that moves the vehicle must never wait on the wire for the pilot's
    /// switch back).
    pub fn autopilot_engaged(&self) -> bool {
        !self.autopilot.lost
            && self
                .autopilot
                .heartbeat
                .is_some_and(|h| h.value.armed && h.value.mode == Px4Mode::Offboard)
    }

    /// A COMMAND_ACK counts only when addressed to this stack
    /// (`target_system`/`target_component` = our ids, as PX4 fills them from
    /// the command's sender) and when it answers a request in flight.
    fn on_ack(&mut self, now_ns: u64, ack: &CommandAck) {
        if !ack.is_for(self.config.own.system, self.config.own.component) {
            self.stats.foreign_acks += 1;
            return;
        }
        if ack.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL {
            if let Some(s) = &mut self.streams
                && s.attempts > 0
            {
                // Accepted or refused, this stream is settled: go on with the next.
                s.next += 1;
                s.attempts = 0;
                s.retry_at_ns = now_ns;
            }
            return;
        }
        let asked = self.engagement.state();
        let unexpected = self.engagement.stats().unexpected_acks;
        self.engagement.on_ack(now_ns, ack);
        if self.engagement.stats().unexpected_acks != unexpected {
            return;
        }
        // The acceptance of the bridge's own mode switch or arming request is
        // as good as a heartbeat saying so: report it now rather than at the
        // next (1 Hz) heartbeat.
        if ack.result != MavResult::MAV_RESULT_ACCEPTED {
            return;
        }
        let Some(hb) = &mut self.autopilot.heartbeat else {
            return;
        };
        match (asked, ack.command) {
            (EngagementState::RequestingOffboard { .. }, MavCmd::MAV_CMD_DO_SET_MODE) => {
                hb.value.mode = Px4Mode::Offboard;
                hb.value.custom_mode = Px4Mode::Offboard.to_custom_mode();
                hb.value.custom_mode_enabled = true;
                hb.rx_ns = now_ns;
            }
            (EngagementState::RequestingArm { .. }, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM) => {
                hb.value.armed = true;
                hb.rx_ns = now_ns;
            }
            _ => {}
        }
    }

    /// The latest time by which [`Bridge::poll`] must be called again, ns.
    pub fn next_deadline_ns(&self) -> u64 {
        let mut t = self.next_heartbeat_ns;
        if let Some(last) = self.last_setpoint_ns {
            t = t.min(last.saturating_add(self.config.setpoint_period_ns));
        } else if let Some(start) = self.start_ns {
            t = t.min(start);
        }
        if let Some(s) = &self.streams {
            t = t.min(s.retry_at_ns);
        }
        if let Some(r) = &self.last_ref
            && self.last_sent_forwarded
        {
            t = t.min(r.stamp_ns.saturating_add(self.config.stale_after_ns));
        }
        t
    }

    /// Advances time to `now_ns`; returns what to send, in order.
    pub fn poll(&mut self, now_ns: u64) -> Vec<Action> {
        let mut out = Vec::new();
        self.poll_into(now_ns, &mut out);
        out
    }

    /// [`Bridge::poll`], appending to `out`: the loop's form, which reuses
    /// the buffer and does not allocate once it has held a cycle's actions.
    pub fn poll_into(&mut self, now_ns: u64, out: &mut Vec<Action>) {
        let start = self.start(now_ns);
        if now_ns >= self.next_heartbeat_ns {
            out.push(Action::Send(onboard_heartbeat_with(self.system_status)));
            self.stats.heartbeats += 1;
            let p = self.config.heartbeat_period_ns;
            let next = self.next_heartbeat_ns.saturating_add(p);
            // Keep the 1 Hz grid; after a long gap restart it from now.
            self.next_heartbeat_ns = if next > now_ns {
                next
            } else {
                now_ns.saturating_add(p)
            };
        }
        self.check_autopilot(now_ns);

        let decision = decide(now_ns, self.last_ref.as_ref(), start, &self.config);
        self.streaming = !matches!(decision, Decision::Stop);
        self.engagement.set_streaming(now_ns, self.streaming);
        let fresh = matches!(
            decision,
            Decision::Stream(_, SetpointSource::Reference { .. })
        );
        self.engagement
            .set_planner_ready(fresh || self.config.engage_without_reference);
        let decision = match decision {
            Decision::Stream(_, SetpointSource::Reference { .. }) if !self.autopilot_engaged() => {
                if self.unsent_ref {
                    self.stats.gated += 1;
                    self.unsent_ref = false;
                }
                Decision::Stream(VelocitySetpoint::ZERO, SetpointSource::Hover)
            }
            d => d,
        };
        if let Decision::Stream(setpoint, source) = decision {
            let due = self
                .last_setpoint_ns
                .is_none_or(|t| now_ns >= t.saturating_add(self.config.setpoint_period_ns));
            let new_ref = self.unsent_ref && matches!(source, SetpointSource::Reference { .. });
            // The moment a reference goes stale, hover at once rather than at the next period.
            let went_stale = source == SetpointSource::Hover && self.last_sent_forwarded;
            if due || new_ref || went_stale {
                let t_ms = (now_ns.saturating_sub(start) / 1_000_000) as u32;
                out.push(Action::SendSetpoint {
                    msg: velocity_setpoint(t_ms, self.config.target, &setpoint),
                    setpoint,
                    source,
                });
                self.last_setpoint_ns = Some(now_ns);
                self.unsent_ref = false;
                self.last_sent_forwarded = source != SetpointSource::Hover;
                match source {
                    SetpointSource::Reference { .. } => self.stats.forwarded += 1,
                    SetpointSource::Hover => self.stats.hover += 1,
                }
            }
        } else {
            self.unsent_ref = false;
        }
        if let Some(cmd) = self.engagement.poll(now_ns) {
            out.push(Action::Send(cmd));
        }
        if let Some(cmd) = self.poll_streams(now_ns) {
            out.push(Action::Send(cmd));
        }
    }

    /// The last setpoint of a stopping bridge: zero velocity and zero yaw
    /// rate in the frame and `type_mask` of every setpoint, so that PX4
    /// holds still until its offboard-loss failsafe takes over instead of
    /// flying the last non-zero setpoint for `COM_OF_LOSS_T`.
    pub fn stop_setpoint(&mut self, now_ns: u64) -> Action {
        let start = self.start(now_ns);
        let t_ms = (now_ns.saturating_sub(start) / 1_000_000) as u32;
        self.last_setpoint_ns = Some(now_ns);
        self.last_sent_forwarded = false;
        self.stats.hover += 1;
        Action::SendSetpoint {
            msg: velocity_setpoint(t_ms, self.config.target, &VelocitySetpoint::ZERO),
            setpoint: VelocitySetpoint::ZERO,
            source: SetpointSource::Hover,
        }
    }

    fn check_autopilot(&mut self, now_ns: u64) {
        let lost = self
            .autopilot
            .heartbeat
            .is_none_or(|h| now_ns.saturating_sub(h.rx_ns) > self.config.autopilot_timeout_ns);
        if lost && !self.autopilot.lost {
            self.stats.autopilot_lost += 1;
            self.streams = None;
        }
        self.autopilot.lost = lost;
        self.engagement.set_autopilot_alive(!lost);
    }

    fn poll_streams(&mut self, now_ns: u64) -> Option<MavMessage> {
        let s = self.streams.as_mut()?;
        if s.attempts >= self.config.stream_request_attempts {
            s.next += 1;
            s.attempts = 0;
        }
        let Some(&(id, hz)) = self.config.streams.get(s.next) else {
            self.streams = None;
            return None;
        };
        if now_ns < s.retry_at_ns {
            return None;
        }
        s.attempts += 1;
        s.retry_at_ns = now_ns.saturating_add(self.config.command_timeout_ns);
        self.stats.stream_requests += 1;
        Some(set_message_interval(
            self.config.target,
            id,
            interval_us_of_rate(hz),
        ))
    }
}
