//! The offboard engagement state machine.
//!
//! Authority stays with the pilot. By default (`request_offboard` off) the
//! bridge never sends a mode or arm command: it streams setpoints so that
//! PX4 accepts the pilot's switch to OFFBOARD, and follows what the
//! autopilot reports:
//!
//! ```text
//!  NotStreaming ──stream on──► Streaming ──heartbeat armed + OFFBOARD──► Engaged
//!       ▲  stream off (any state)  ▲                                       │
//!       └──────────────────────────┴────── autopilot left OFFBOARD / disarmed
//! ```
//!
//! Bench only (`request_offboard`, optionally `request_arm`): after the
//! prestream time the bridge asks for OFFBOARD, then arms; requests are
//! re-sent after `command_timeout_ns` without a COMMAND_ACK and
//! `retry_interval_ns` after a refusal. Any change the bridge did not ask
//! for — the vehicle leaving OFFBOARD or disarming after the bridge took it,
//! or the mode switched away while it was asking — latches an override:
//!
//! ```text
//!  Streaming ──prestream, autopilot seen, planner ready──► RequestingOffboard ──► RequestingArm ──► Engaged
//!                                                               │ pilot moved       │ left OFFBOARD   │ left OFFBOARD,
//!                                                               ▼                   ▼                 ▼ disarmed
//!                                                       Overridden (latched: no command until an operator clears it)
//! ```
//!
//! The latch survives the stream stopping and starting again; the bridge
//! persists it ([`Engagement::take_new_override`]) so that it also survives a
//! restart ([`Engagement::restore_override`]), and only
//! [`Engagement::clear_override`] (an operator's action) lifts it. While
//! latched the pilot may still select OFFBOARD by hand, and the state then
//! reads Engaged: the mission runs whenever the autopilot is armed in
//! OFFBOARD, by the pilot's choice.

use uam_mavlink_link::mavlink::dialects::common::{MavCmd, MavMessage, MavResult};
use uam_mavlink_link::messages::{arm_disarm, set_mode};
use uam_mavlink_link::telemetry::{CommandAck, Heartbeat};
use uam_mavlink_link::{Px4Mode, Target};

/// Where the engagement stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EngagementState {
    /// No setpoints are sent (no references for too long, or not started).
    NotStreaming,
    /// Setpoints stream; waiting for the pilot (or, bench only, for the
    /// prestream time and an autopilot heartbeat before asking for OFFBOARD).
    Streaming {
        /// When streaming started, ns.
        since_ns: u64,
    },
    /// Bench only: DO_SET_MODE(OFFBOARD) sent, waiting for its acceptance.
    RequestingOffboard {
        /// Requests sent so far.
        attempt: u32,
        /// When to send the next request, ns.
        retry_at_ns: u64,
    },
    /// Bench only: COMPONENT_ARM_DISARM(1) sent, waiting for its acceptance.
    RequestingArm {
        /// Requests sent so far.
        attempt: u32,
        /// When to send the next request, ns.
        retry_at_ns: u64,
    },
    /// The autopilot reports armed and OFFBOARD: references fly the vehicle.
    Engaged,
    /// Bench only: an override is latched; no command goes out until an
    /// operator clears it.
    Overridden,
}

impl EngagementState {
    /// A small stable code for the health topic: 0 NotStreaming, 1 Streaming,
    /// 2 RequestingOffboard, 3 RequestingArm, 4 Engaged, 5 Overridden.
    pub fn code(&self) -> u8 {
        match self {
            Self::NotStreaming => 0,
            Self::Streaming { .. } => 1,
            Self::RequestingOffboard { .. } => 2,
            Self::RequestingArm { .. } => 3,
            Self::Engaged => 4,
            Self::Overridden => 5,
        }
    }

    /// Name for logs and health.
    pub fn name(&self) -> &'static str {
        match self {
            Self::NotStreaming => "not-streaming",
            Self::Streaming { .. } => "streaming",
            Self::RequestingOffboard { .. } => "requesting-offboard",
            Self::RequestingArm { .. } => "requesting-arm",
            Self::Engaged => "engaged",
            Self::Overridden => "overridden",
        }
    }
}

/// Timing and options of the engagement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EngagementConfig {
    /// The autopilot.
    pub target: Target,
    /// Bench only: ask for OFFBOARD (off: never send a mode command).
    pub request_offboard: bool,
    /// Bench only: arm after OFFBOARD is accepted (needs `request_offboard`).
    pub request_arm: bool,
    /// Streaming time before asking for OFFBOARD, ns.
    pub prestream_ns: u64,
    /// Resend after this long without an ACK, ns.
    pub command_timeout_ns: u64,
    /// Resend this long after a refusal, ns.
    pub retry_interval_ns: u64,
}

/// Counters of the engagement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EngagementStats {
    /// DO_SET_MODE(OFFBOARD) requests sent.
    pub offboard_requests: u64,
    /// Arm requests sent.
    pub arm_requests: u64,
    /// Requests refused by the autopilot.
    pub refusals: u64,
    /// Requests re-sent because no ACK came.
    pub timeouts: u64,
    /// Times the autopilot left OFFBOARD (or disarmed) while engaged.
    pub overrides: u64,
    /// ACKs of a mode or arm command with no such request in flight, ignored.
    pub unexpected_acks: u64,
}

/// What the engagement last learnt from the autopilot's heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Seen {
    mode: Px4Mode,
    armed: bool,
}

/// The engagement state machine. Feed it the streaming decision, heartbeats
/// and ACKs; [`Engagement::poll`] returns the command to send, if any (never
/// one unless `request_offboard` is on and no override is latched).
#[derive(Debug, Clone)]
pub struct Engagement {
    config: EngagementConfig,
    state: EngagementState,
    seen: Option<Seen>,
    autopilot_alive: bool,
    planner_ready: bool,
    /// A request was sent and neither answered nor refused yet.
    awaiting_ack: bool,
    /// Bench: the vehicle has been armed in OFFBOARD since the last latch
    /// or clear; leaving that is an override.
    in_control: bool,
    /// Bench: the latched override's reason.
    latched: Option<String>,
    /// A latch not yet handed out by [`Engagement::take_new_override`].
    new_latch: bool,
    stats: EngagementStats,
}

fn refused(result: MavResult) -> bool {
    !matches!(
        result,
        MavResult::MAV_RESULT_ACCEPTED | MavResult::MAV_RESULT_IN_PROGRESS
    )
}

fn describe(s: Seen) -> String {
    format!(
        "{} {}",
        s.mode.name(),
        if s.armed { "armed" } else { "disarmed" }
    )
}

impl Engagement {
    /// Starts in [`EngagementState::NotStreaming`], with no override latched.
    pub fn new(config: EngagementConfig) -> Self {
        Self {
            config,
            state: EngagementState::NotStreaming,
            seen: None,
            autopilot_alive: false,
            planner_ready: true,
            awaiting_ack: false,
            in_control: false,
            latched: None,
            new_latch: false,
            stats: EngagementStats::default(),
        }
    }

    /// Current state.
    pub fn state(&self) -> EngagementState {
        self.state
    }

    /// Counters.
    pub fn stats(&self) -> EngagementStats {
        self.stats
    }

    fn bench(&self) -> bool {
        self.config.request_offboard
    }

    /// The reason of the latched override, if one is latched (bench only).
    pub fn override_reason(&self) -> Option<&str> {
        self.latched.as_deref()
    }

    /// An override latched in an earlier run (read from its file at start).
    /// Ignored unless `request_offboard` is on.
    pub fn restore_override(&mut self, reason: String) {
        if self.bench() {
            self.latched = Some(reason);
            if !matches!(
                self.state,
                EngagementState::NotStreaming | EngagementState::Engaged
            ) {
                self.state = EngagementState::Overridden;
            }
            self.awaiting_ack = false;
        }
    }

    /// The reason of an override latched since the last call (to persist).
    pub fn take_new_override(&mut self) -> Option<String> {
        if std::mem::take(&mut self.new_latch) {
            self.latched.clone()
        } else {
            None
        }
    }

    /// The operator cleared the override: a new engagement cycle may start.
    pub fn clear_override(&mut self, now_ns: u64) {
        self.latched = None;
        self.new_latch = false;
        self.in_control = false;
        if self.state == EngagementState::Overridden {
            self.state = EngagementState::Streaming { since_ns: now_ns };
        }
    }

    fn latch(&mut self, reason: String) {
        if self.latched.is_none() {
            self.latched = Some(reason);
            self.new_latch = true;
        }
        self.in_control = false;
        self.awaiting_ack = false;
        self.state = EngagementState::Overridden;
    }

    fn offboard_seen(&self) -> bool {
        self.seen.is_some_and(|s| s.mode == Px4Mode::Offboard)
    }

    fn armed_seen(&self) -> bool {
        self.seen.is_some_and(|s| s.armed)
    }

    /// The state while streaming and not engaged.
    fn waiting(&self, now_ns: u64) -> EngagementState {
        if self.latched.is_some() {
            EngagementState::Overridden
        } else {
            EngagementState::Streaming { since_ns: now_ns }
        }
    }

    /// The state after OFFBOARD is confirmed (bench).
    fn after_offboard(&mut self, now_ns: u64) -> EngagementState {
        if self.config.request_arm && !self.armed_seen() {
            EngagementState::RequestingArm {
                attempt: 0,
                retry_at_ns: now_ns,
            }
        } else if self.armed_seen() {
            self.in_control = true;
            EngagementState::Engaged
        } else {
            // OFFBOARD, waiting for the pilot to arm.
            EngagementState::Streaming { since_ns: now_ns }
        }
    }

    /// Whether setpoints are streamed now (from the setpoint decision).
    pub fn set_streaming(&mut self, now_ns: u64, streaming: bool) {
        let before = self.state.code();
        match (streaming, self.state) {
            (false, _) => self.state = EngagementState::NotStreaming,
            (true, EngagementState::NotStreaming) => {
                self.state = if self.offboard_seen() && self.armed_seen() {
                    EngagementState::Engaged
                } else {
                    self.waiting(now_ns)
                }
            }
            (true, _) => {}
        }
        self.note_change(before);
    }

    /// A new state has no request in flight. On the bench, once engaged
    /// (by the bridge's requests or the pilot's switch) leaving it latches.
    fn note_change(&mut self, before: u8) {
        if self.state.code() != before {
            self.awaiting_ack = false;
        }
        if self.bench() && self.state == EngagementState::Engaged {
            self.in_control = true;
        }
    }

    /// Whether the autopilot's heartbeat is current (not lost).
    pub fn set_autopilot_alive(&mut self, alive: bool) {
        self.autopilot_alive = alive;
    }

    /// Whether the first OFFBOARD request may go out as far as the planner is
    /// concerned (true by default; the bridge holds it until a fresh reference).
    pub fn set_planner_ready(&mut self, ready: bool) {
        self.planner_ready = ready;
    }

    /// An autopilot heartbeat.
    pub fn on_heartbeat(&mut self, now_ns: u64, hb: &Heartbeat) {
        let before = self.state.code();
        self.autopilot_alive = true;
        let prev = self.seen;
        let now = Seen {
            mode: hb.mode,
            armed: hb.armed,
        };
        self.seen = Some(now);
        let offboard = hb.mode == Px4Mode::Offboard;
        let engaged = offboard && hb.armed;
        if self.bench() {
            self.bench_heartbeat(now_ns, prev, now);
        }
        self.state = match self.state {
            EngagementState::NotStreaming => EngagementState::NotStreaming,
            EngagementState::Engaged if !engaged => {
                self.stats.overrides += 1;
                self.waiting(now_ns)
            }
            EngagementState::Streaming { .. } | EngagementState::Overridden if engaged => {
                EngagementState::Engaged
            }
            s => s,
        };
        self.note_change(before);
    }

    /// The bench-mode part of a heartbeat: confirmations of our requests and
    /// the changes we did not ask for.
    fn bench_heartbeat(&mut self, now_ns: u64, prev: Option<Seen>, now: Seen) {
        let offboard = now.mode == Px4Mode::Offboard;
        if self.in_control && !(offboard && now.armed) {
            self.stats.overrides += 1;
            let was = prev.map_or_else(|| "unknown".into(), describe);
            self.latch(format!(
                "autopilot went from {was} to {} without a request from the companion",
                describe(now)
            ));
            return;
        }
        match self.state {
            EngagementState::RequestingOffboard { .. } if offboard => {
                self.state = self.after_offboard(now_ns);
            }
            EngagementState::RequestingOffboard { .. }
                if prev.is_some_and(|p| p.mode != now.mode || (p.armed && !now.armed)) =>
            {
                let was = prev.map_or_else(|| "unknown".into(), describe);
                self.latch(format!(
                    "pilot moved the vehicle from {was} to {} while the companion asked for OFFBOARD",
                    describe(now)
                ));
            }
            EngagementState::RequestingArm { .. } if !offboard => {
                self.latch(format!(
                    "autopilot left OFFBOARD for {} before arming",
                    describe(now)
                ));
            }
            EngagementState::RequestingArm { .. } if now.armed => {
                self.in_control = true;
                self.state = EngagementState::Engaged;
            }
            _ => {}
        }
    }

    /// A COMMAND_ACK addressed to the bridge (the caller checks the address).
    /// Counts only when it answers the request in flight.
    pub fn on_ack(&mut self, now_ns: u64, ack: &CommandAck) {
        let before = self.state.code();
        let c = self.config;
        let answers = self.awaiting_ack
            && matches!(
                (self.state, ack.command),
                (
                    EngagementState::RequestingOffboard { .. },
                    MavCmd::MAV_CMD_DO_SET_MODE
                ) | (
                    EngagementState::RequestingArm { .. },
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM
                )
            );
        if !answers {
            if matches!(
                ack.command,
                MavCmd::MAV_CMD_DO_SET_MODE | MavCmd::MAV_CMD_COMPONENT_ARM_DISARM
            ) {
                self.stats.unexpected_acks += 1;
            }
            return;
        }
        self.state = match (self.state, ack.result) {
            (EngagementState::RequestingOffboard { .. }, MavResult::MAV_RESULT_ACCEPTED) => {
                self.seen = self.seen.map(|s| Seen {
                    mode: Px4Mode::Offboard,
                    ..s
                });
                self.after_offboard(now_ns)
            }
            (EngagementState::RequestingArm { .. }, MavResult::MAV_RESULT_ACCEPTED) => {
                self.seen = self.seen.map(|s| Seen { armed: true, ..s });
                self.in_control = true;
                EngagementState::Engaged
            }
            (
                EngagementState::RequestingOffboard { attempt, .. },
                MavResult::MAV_RESULT_IN_PROGRESS,
            ) => EngagementState::RequestingOffboard {
                attempt,
                retry_at_ns: now_ns.saturating_add(c.command_timeout_ns),
            },
            (EngagementState::RequestingArm { attempt, .. }, MavResult::MAV_RESULT_IN_PROGRESS) => {
                EngagementState::RequestingArm {
                    attempt,
                    retry_at_ns: now_ns.saturating_add(c.command_timeout_ns),
                }
            }
            (EngagementState::RequestingOffboard { attempt, .. }, r) if refused(r) => {
                self.stats.refusals += 1;
                self.awaiting_ack = false;
                EngagementState::RequestingOffboard {
                    attempt,
                    retry_at_ns: now_ns.saturating_add(c.retry_interval_ns),
                }
            }
            (EngagementState::RequestingArm { attempt, .. }, r) if refused(r) => {
                self.stats.refusals += 1;
                self.awaiting_ack = false;
                EngagementState::RequestingArm {
                    attempt,
                    retry_at_ns: now_ns.saturating_add(c.retry_interval_ns),
                }
            }
            (s, _) => s,
        };
        self.note_change(before);
    }

    /// Advances time; returns the command to send now, if any. Never one
    /// without `request_offboard`, or while an override is latched.
    pub fn poll(&mut self, now_ns: u64) -> Option<MavMessage> {
        if !self.bench() || self.latched.is_some() {
            return None;
        }
        let c = self.config;
        match self.state {
            EngagementState::Streaming { since_ns }
                if now_ns.saturating_sub(since_ns) >= c.prestream_ns
                    && self.autopilot_alive
                    && self.planner_ready
                    && !self.offboard_seen() =>
            {
                self.state = EngagementState::RequestingOffboard {
                    attempt: 0,
                    retry_at_ns: now_ns,
                };
                self.poll(now_ns)
            }
            EngagementState::Streaming { since_ns }
                if now_ns.saturating_sub(since_ns) >= c.prestream_ns
                    && self.autopilot_alive
                    && self.planner_ready
                    && c.request_arm
                    && !self.armed_seen() =>
            {
                // Already OFFBOARD (the pilot's switch): arm, as asked.
                self.state = EngagementState::RequestingArm {
                    attempt: 0,
                    retry_at_ns: now_ns,
                };
                self.poll(now_ns)
            }
            EngagementState::RequestingOffboard {
                attempt,
                retry_at_ns,
            } if now_ns >= retry_at_ns => {
                if self.awaiting_ack {
                    self.stats.timeouts += 1;
                }
                self.awaiting_ack = true;
                self.stats.offboard_requests += 1;
                self.state = EngagementState::RequestingOffboard {
                    attempt: attempt + 1,
                    retry_at_ns: now_ns.saturating_add(c.command_timeout_ns),
                };
                Some(set_mode(c.target, Px4Mode::Offboard))
            }
            EngagementState::RequestingArm {
                attempt,
                retry_at_ns,
            } if now_ns >= retry_at_ns => {
                if self.awaiting_ack {
                    self.stats.timeouts += 1;
                }
                self.awaiting_ack = true;
                self.stats.arm_requests += 1;
                self.state = EngagementState::RequestingArm {
                    attempt: attempt + 1,
                    retry_at_ns: now_ns.saturating_add(c.command_timeout_ns),
                };
                Some(arm_disarm(c.target, true))
            }
            _ => None,
        }
    }
}
