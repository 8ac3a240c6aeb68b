//! The offboard engagement state machine.
//!
//! ```text
//!  NotStreaming ──stream on──► Streaming ──prestream elapsed, autopilot seen, planner ready──► RequestingOffboard
//!       ▲                        │  (autopilot already OFFBOARD: skip ahead)      │ ACK accepted or
//!       │ stream off             │                                                │ heartbeat OFFBOARD
//!       │ (from any state)       ▼                                                ▼
//!       │                    Engaged ◄──ACK accepted or heartbeat armed── RequestingArm (if `arm`)
//!       │                        │ autopilot left OFFBOARD / disarmed
//!       │                        ▼
//!       └──────────────────  Overridden ──heartbeat OFFBOARD (and armed)──► Engaged
//! ```
//!
//! Requests are re-sent after `command_timeout_ns` without a COMMAND_ACK and
//! `retry_interval_ns` after a refusal (DENIED, TEMPORARILY_REJECTED, FAILED…).
//! `Overridden` means the pilot or the autopilot's failsafe took the vehicle
//! out of OFFBOARD (or disarmed it): the bridge keeps streaming but does not
//! take control back on its own; only a new engagement cycle (streaming
//! stopped and restarted) or the autopilot returning to OFFBOARD re-engages.

use uam_mavlink_link::mavlink::dialects::common::{MavCmd, MavMessage, MavResult};
use uam_mavlink_link::messages::{arm_disarm, set_mode};
use uam_mavlink_link::telemetry::{CommandAck, Heartbeat};
use uam_mavlink_link::{Px4Mode, Target};

/// Where the engagement stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EngagementState {
    /// No setpoints are sent (no references for too long, or not started).
    NotStreaming,
    /// Setpoints stream; waiting for the prestream time and an autopilot heartbeat.
    Streaming {
        /// When streaming started, ns.
        since_ns: u64,
    },
    /// DO_SET_MODE(OFFBOARD) sent, waiting for its acceptance.
    RequestingOffboard {
        /// Requests sent so far.
        attempt: u32,
        /// When to send the next request, ns.
        retry_at_ns: u64,
    },
    /// COMPONENT_ARM_DISARM(1) sent, waiting for its acceptance.
    RequestingArm {
        /// Requests sent so far.
        attempt: u32,
        /// When to send the next request, ns.
        retry_at_ns: u64,
    },
    /// OFFBOARD (and armed, if arming is configured): references fly the vehicle.
    Engaged,
    /// The autopilot left OFFBOARD or disarmed while engaged; not fought.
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
    /// Arm after OFFBOARD is accepted.
    pub arm: bool,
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
    /// Times the autopilot left OFFBOARD while engaged.
    pub overrides: u64,
}

/// What the engagement last learnt from the autopilot's heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Seen {
    mode: Px4Mode,
    armed: bool,
}

/// The engagement state machine. Feed it the streaming decision, heartbeats
/// and ACKs; [`Engagement::poll`] returns the command to send, if any.
#[derive(Debug, Clone)]
pub struct Engagement {
    config: EngagementConfig,
    state: EngagementState,
    seen: Option<Seen>,
    autopilot_alive: bool,
    planner_ready: bool,
    /// A request was sent and neither answered nor refused yet.
    awaiting_ack: bool,
    stats: EngagementStats,
}

fn refused(result: MavResult) -> bool {
    !matches!(
        result,
        MavResult::MAV_RESULT_ACCEPTED | MavResult::MAV_RESULT_IN_PROGRESS
    )
}

impl Engagement {
    /// Starts in [`EngagementState::NotStreaming`].
    pub fn new(config: EngagementConfig) -> Self {
        Self {
            config,
            state: EngagementState::NotStreaming,
            seen: None,
            autopilot_alive: false,
            planner_ready: true,
            awaiting_ack: false,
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

    fn offboard_seen(&self) -> bool {
        self.seen.is_some_and(|s| s.mode == Px4Mode::Offboard)
    }

    fn armed_seen(&self) -> bool {
        self.seen.is_some_and(|s| s.armed)
    }

    /// The state after OFFBOARD is confirmed.
    fn after_offboard(&self, now_ns: u64) -> EngagementState {
        if self.config.arm && !self.armed_seen() {
            EngagementState::RequestingArm {
                attempt: 0,
                retry_at_ns: now_ns,
            }
        } else {
            EngagementState::Engaged
        }
    }

    /// Whether setpoints are streamed now (from the setpoint decision).
    pub fn set_streaming(&mut self, now_ns: u64, streaming: bool) {
        let before = self.state.code();
        match (streaming, self.state) {
            (false, _) => self.state = EngagementState::NotStreaming,
            (true, EngagementState::NotStreaming) => {
                self.state = EngagementState::Streaming { since_ns: now_ns }
            }
            (true, _) => {}
        }
        self.note_change(before);
    }

    /// A new state has no request in flight.
    fn note_change(&mut self, before: u8) {
        if self.state.code() != before {
            self.awaiting_ack = false;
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
        self.seen = Some(Seen {
            mode: hb.mode,
            armed: hb.armed,
        });
        let offboard = hb.mode == Px4Mode::Offboard;
        let ok = offboard && (hb.armed || !self.config.arm);
        self.state = match self.state {
            EngagementState::RequestingOffboard { .. } if offboard => self.after_offboard(now_ns),
            EngagementState::RequestingArm { .. } if !offboard => {
                // Fell out of OFFBOARD before arming: ask again.
                EngagementState::RequestingOffboard {
                    attempt: 0,
                    retry_at_ns: now_ns.saturating_add(self.config.retry_interval_ns),
                }
            }
            EngagementState::RequestingArm { .. } if hb.armed => EngagementState::Engaged,
            EngagementState::Engaged if !ok => {
                self.stats.overrides += 1;
                EngagementState::Overridden
            }
            EngagementState::Overridden if ok => EngagementState::Engaged,
            s => s,
        };
        self.note_change(before);
    }

    /// A COMMAND_ACK from the autopilot.
    pub fn on_ack(&mut self, now_ns: u64, ack: &CommandAck) {
        let before = self.state.code();
        let c = self.config;
        self.state = match (self.state, ack.command) {
            (EngagementState::RequestingOffboard { attempt, .. }, MavCmd::MAV_CMD_DO_SET_MODE) => {
                match ack.result {
                    MavResult::MAV_RESULT_ACCEPTED => self.after_offboard(now_ns),
                    MavResult::MAV_RESULT_IN_PROGRESS => EngagementState::RequestingOffboard {
                        attempt,
                        retry_at_ns: now_ns.saturating_add(c.command_timeout_ns),
                    },
                    r if refused(r) => {
                        self.stats.refusals += 1;
                        self.awaiting_ack = false;
                        EngagementState::RequestingOffboard {
                            attempt,
                            retry_at_ns: now_ns.saturating_add(c.retry_interval_ns),
                        }
                    }
                    _ => self.state,
                }
            }
            (
                EngagementState::RequestingArm { attempt, .. },
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            ) => match ack.result {
                MavResult::MAV_RESULT_ACCEPTED => EngagementState::Engaged,
                MavResult::MAV_RESULT_IN_PROGRESS => EngagementState::RequestingArm {
                    attempt,
                    retry_at_ns: now_ns.saturating_add(c.command_timeout_ns),
                },
                _ => {
                    self.stats.refusals += 1;
                    self.awaiting_ack = false;
                    EngagementState::RequestingArm {
                        attempt,
                        retry_at_ns: now_ns.saturating_add(c.retry_interval_ns),
                    }
                }
            },
            (s, _) => s,
        };
        self.note_change(before);
    }

    /// Advances time; returns the command to send now, if any.
    pub fn poll(&mut self, now_ns: u64) -> Option<MavMessage> {
        let c = self.config;
        match self.state {
            EngagementState::Streaming { since_ns }
                if now_ns.saturating_sub(since_ns) >= c.prestream_ns
                    && self.autopilot_alive
                    && self.planner_ready =>
            {
                if self.offboard_seen() {
                    self.state = self.after_offboard(now_ns);
                    return self.poll(now_ns);
                }
                self.state = EngagementState::RequestingOffboard {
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
