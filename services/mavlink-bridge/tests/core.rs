//! The bridge core against the emulated autopilot's state machine, in
//! lockstep on a shared simulated time (no sockets, no wall clock).

use uam_mavlink_bridge::{
    Action, Bridge, BridgeConfig, Checked, EngagementState, Reference, SetpointSource,
};
use uam_mavlink_link::mavlink::dialects::common::{MavCmd, MavMessage, MavResult, MavType};
use uam_mavlink_link::messages::{message_id, parse_velocity_setpoint, px4_heartbeat};
use uam_mavlink_link::{MavHeader, Px4Mode, VelocitySetpoint};
use uam_px4_emu::{EmulatorConfig, PlantState, Px4Emulator};

const MS: u64 = 1_000_000;
const FROM_AP: MavHeader = MavHeader {
    system_id: 1,
    component_id: 1,
    sequence: 0,
};
const FROM_BRIDGE: MavHeader = MavHeader {
    system_id: 1,
    component_id: 191,
    sequence: 0,
};

struct Rig {
    bridge: Bridge,
    ap: Px4Emulator,
    sent: Vec<(u64, Action)>,
}

impl Rig {
    fn new(config: BridgeConfig) -> Self {
        Self {
            bridge: Bridge::new(config).unwrap(),
            ap: Px4Emulator::new(EmulatorConfig::no_ev_needed()),
            sent: Vec::new(),
        }
    }

    /// Runs 1 ms steps over `[from, to)` ms; `reference(t_ms)` may give a reference to feed.
    fn run(&mut self, from: u64, to: u64, reference: impl Fn(u64) -> Option<VelocitySetpoint>) {
        for t in from..to {
            let now = t * MS;
            if let Some(sp) = reference(t) {
                self.bridge.on_reference(
                    now,
                    Reference {
                        stamp_ns: now,
                        setpoint: sp,
                    },
                );
            }
            for a in self.bridge.poll(now) {
                for reply in self.ap.handle(now, &FROM_BRIDGE, a.message()) {
                    self.bridge.on_message(now, &FROM_AP, &reply);
                }
                self.sent.push((now, a));
            }
            for m in self.ap.tick(now, &PlantState::default()) {
                self.bridge.on_message(now, &FROM_AP, &m);
            }
        }
    }

    fn setpoints_in(&self, from: u64, to: u64) -> Vec<(u64, VelocitySetpoint, SetpointSource)> {
        self.sent
            .iter()
            .filter(|(t, _)| (from * MS..to * MS).contains(t))
            .filter_map(|(t, a)| match a {
                Action::SendSetpoint {
                    setpoint,
                    source,
                    msg,
                } => {
                    let MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) = msg else {
                        panic!()
                    };
                    let wire = parse_velocity_setpoint(d).expect("a velocity setpoint");
                    let err = (0..3)
                        .map(|i| (wire.velocity_enu_mps[i] - setpoint.velocity_enu_mps[i]).abs())
                        .fold(
                            (wire.yaw_rate_radps - setpoint.yaw_rate_radps).abs(),
                            f64::max,
                        );
                    assert!(err < 1e-6, "message matches the setpoint");
                    Some((*t, *setpoint, *source))
                }
                Action::Send(_) => None,
            })
            .collect()
    }

    fn commands(&self, cmd: MavCmd) -> usize {
        self.sent
            .iter()
            .filter(|(_, a)| matches!(a.message(), MavMessage::COMMAND_LONG(c) if c.command == cmd))
            .count()
    }
}

/// Bench settings: the bridge asks for OFFBOARD and arms.
fn bench() -> BridgeConfig {
    BridgeConfig {
        request_offboard: true,
        request_arm: true,
        ..BridgeConfig::default()
    }
}

fn v(x: f64, y: f64, z: f64, r: f64) -> VelocitySetpoint {
    VelocitySetpoint {
        velocity_enu_mps: [x, y, z],
        yaw_rate_radps: r,
    }
}

#[test]
fn heartbeat_at_one_hertz_and_setpoints_at_the_configured_rate() {
    let mut rig = Rig::new(BridgeConfig::default());
    rig.run(0, 3_000, |t| {
        Some(v(0.1, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10))
    });
    let beats: Vec<u64> = rig
        .sent
        .iter()
        .filter(|(_, a)| matches!(a.message(), MavMessage::HEARTBEAT(h) if h.mavtype == MavType::MAV_TYPE_ONBOARD_CONTROLLER))
        .map(|(t, _)| t / MS)
        .collect();
    assert_eq!(beats, [0, 1_000, 2_000]);
    // Before engagement the bridge already streams, zero velocity at the
    // setpoint period (50 Hz): a reference moves nothing until the pilot has
    // armed and selected OFFBOARD.
    let before = rig.setpoints_in(0, 1_000);
    assert!((49..=51).contains(&before.len()), "{}", before.len());
    assert!(
        before
            .iter()
            .all(|(_, sp, src)| *sp == VelocitySetpoint::ZERO && *src == SetpointSource::Hover)
    );
    assert_eq!(rig.bridge.status(3_000 * MS).stats.gated, 300);
    // Engaged, a fresh reference every 10 ms is forwarded as it comes.
    use uam_px4_emu::PilotAction;
    rig.ap.pilot(3_000 * MS, PilotAction::Arm);
    rig.ap
        .pilot(3_000 * MS, PilotAction::SetMode(Px4Mode::Offboard));
    rig.run(3_000, 5_000, |t| {
        Some(v(0.1, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10))
    });
    let engaged = rig.setpoints_in(4_000, 5_000);
    assert!((99..=101).contains(&engaged.len()), "{}", engaged.len());
    assert!(
        engaged
            .iter()
            .all(|(_, _, src)| matches!(src, SetpointSource::Reference { .. }))
    );
}

#[test]
fn a_pilots_switch_out_of_offboard_stops_the_forwarding_within_one_current_mode_period() {
    use uam_px4_emu::PilotAction;
    let mut rig = Rig::new(BridgeConfig::default());
    let fly = |t: u64| Some(v(0.3, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10));
    rig.run(0, 1_000, fly);
    rig.ap.pilot(1_000 * MS, PilotAction::Arm);
    rig.ap
        .pilot(1_000 * MS, PilotAction::SetMode(Px4Mode::Offboard));
    rig.run(1_000, 2_500, fly);
    // CURRENT_MODE was asked for at 50 Hz.
    assert_eq!(
        rig.ap.stream_period_ns(message_id::CURRENT_MODE),
        Some(20 * MS)
    );
    assert!(rig.bridge.autopilot_engaged());
    // The pilot takes over at 2 505 ms, between two heartbeats.
    rig.ap
        .pilot(2_505 * MS, PilotAction::SetMode(Px4Mode::Position));
    rig.run(2_505, 3_000, fly);
    let announced = rig.ap.mode_announced_ns().unwrap() / MS;
    assert!(announced <= 2_525, "CURRENT_MODE at {announced} ms");
    let moving: Vec<u64> = rig
        .setpoints_in(2_505, 3_000)
        .iter()
        .filter(|(_, sp, _)| *sp != VelocitySetpoint::ZERO)
        .map(|(t, _, _)| t / MS)
        .collect();
    assert!(
        moving.iter().all(|&t| t <= announced),
        "moving setpoints after the mode was on the wire: {moving:?}"
    );
    assert!(!rig.bridge.autopilot_engaged());
    assert!(rig.bridge.status(3_000 * MS).stats.mode_updates >= 1);
}

#[test]
fn engages_offboard_and_arms_then_forwards_references() {
    let mut rig = Rig::new(bench());
    rig.run(0, 1_500, |t| {
        Some(v(0.5, -0.25, 0.2, 0.1)).filter(|_| t % 20 == 0)
    });
    assert_eq!(rig.bridge.state(), EngagementState::Engaged);
    assert_eq!(rig.ap.mode(), Px4Mode::Offboard);
    assert!(rig.ap.armed());
    assert_eq!(rig.commands(MavCmd::MAV_CMD_DO_SET_MODE), 1);
    assert_eq!(rig.commands(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM), 1);
    let cmd = rig.ap.command().setpoint;
    assert!((cmd.velocity_enu_mps[0] - 0.5).abs() < 1e-6);
    assert!((cmd.velocity_enu_mps[1] + 0.25).abs() < 1e-6);
    assert!((cmd.velocity_enu_mps[2] - 0.2).abs() < 1e-6);
    assert!((cmd.yaw_rate_radps - 0.1).abs() < 1e-6);
    // Telemetry rates were asked for, one request per configured stream.
    assert_eq!(rig.commands(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL), 4);
    assert_eq!(rig.ap.stream_period_ns(message_id::ATTITUDE), Some(20 * MS));
    assert_eq!(
        rig.ap.stream_period_ns(message_id::EXTENDED_SYS_STATE),
        Some(200 * MS)
    );
    let landed = rig
        .bridge
        .autopilot()
        .landed
        .expect("EXTENDED_SYS_STATE taken");
    assert_eq!(
        landed.value,
        uam_mavlink_link::mavlink::dialects::common::MavLandedState::MAV_LANDED_STATE_IN_AIR
    );
    assert!(rig.bridge.autopilot().local_position.is_some());
    assert!(rig.bridge.autopilot().attitude.is_some());
    assert!(!rig.bridge.status(1_500 * MS).autopilot_lost);
}

#[test]
fn refused_offboard_is_retried_until_accepted() {
    // PX4 takes OFFBOARD once a setpoint came within COM_OF_LOSS_T, and only
    // with a position estimate: here the autopilot has external vision only
    // from 1 s on, so the first requests are refused.
    let config = BridgeConfig {
        prestream_ns: 0,
        ..bench()
    };
    let mut rig = Rig::new(config);
    rig.ap = Px4Emulator::new(EmulatorConfig::default());
    let ev = uam_mavlink_link::vision_odometry(&uam_mavlink_link::VisionPose {
        time_usec: 0,
        position_enu_m: [0.0; 3],
        quat_wxyz: [1.0, 0.0, 0.0, 0.0],
        reset_counter: 0,
        quality: 100,
    });
    for t0 in (0..3_000).step_by(20) {
        if t0 >= 1_000 {
            rig.ap.handle(t0 * MS, &FROM_BRIDGE, &ev);
        }
        rig.run(t0, t0 + 20, |t| {
            Some(v(0.0, 0.0, 0.1, 0.0)).filter(|_| t % 20 == 0)
        });
    }
    assert!(rig.ap.stats().offboard_refusals >= 1);
    assert!(rig.commands(MavCmd::MAV_CMD_DO_SET_MODE) >= 2);
    assert_eq!(rig.bridge.state(), EngagementState::Engaged);
    assert!(rig.bridge.status(3_000 * MS).engagement.refusals >= 1);
}

#[test]
fn stale_references_hover_then_absent_references_stop_the_stream_and_the_autopilot_holds() {
    let mut rig = Rig::new(bench());
    rig.run(0, 2_000, |t| {
        Some(v(0.5, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10))
    });
    assert_eq!(rig.bridge.state(), EngagementState::Engaged);
    // The planner stops at 2000 ms (its last reference was at 1990 ms).
    rig.run(2_000, 4_500, |_| None);
    let after = rig.setpoints_in(1_990, 4_500);
    for (t, sp, src) in &after {
        let age = t / MS - 1_990;
        if age < 100 {
            assert_eq!(
                *src,
                SetpointSource::Reference {
                    stamp_ns: 1_990 * MS
                }
            );
        } else {
            assert_eq!(
                (*sp, *src),
                (VelocitySetpoint::ZERO, SetpointSource::Hover),
                "at {t}"
            );
        }
    }
    // Zero within 150 ms of the last reference, and a hover stream at 50 Hz until 1 s.
    let first_zero = after
        .iter()
        .find(|(_, _, s)| *s == SetpointSource::Hover)
        .unwrap()
        .0
        / MS;
    // Hover is sent the moment the reference turns stale (100 ms), not a period later.
    assert_eq!(first_zero, 1_990 + 100);
    let last = after.last().unwrap().0 / MS;
    assert!(
        (2_970..=2_991).contains(&last),
        "streaming stops 1 s after the last sample: {last}"
    );
    assert_eq!(rig.bridge.state(), EngagementState::NotStreaming);
    assert!(!rig.bridge.status(4_500 * MS).streaming);
    // The autopilot fell back to hold about 1 s after the last setpoint.
    assert_eq!(rig.ap.mode(), Px4Mode::AutoLoiter);
    assert_eq!(rig.ap.stats().offboard_losses, 1);
    assert_eq!(rig.ap.command().setpoint, VelocitySetpoint::ZERO);
    // Heartbeats continue while not streaming.
    let late_beats = rig
        .sent
        .iter()
        .filter(|(t, a)| *t >= 3_000 * MS && matches!(a, Action::Send(MavMessage::HEARTBEAT(_))))
        .count();
    assert_eq!(late_beats, 2);
}

#[test]
fn a_new_reference_after_a_stop_does_not_take_control_again() {
    let mut rig = Rig::new(bench());
    rig.run(0, 2_000, |t| {
        Some(v(0.5, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10))
    });
    assert_eq!(rig.bridge.state(), EngagementState::Engaged);
    rig.run(2_000, 4_500, |_| None);
    // PX4's offboard-loss failsafe: a mode change the bridge did not ask for.
    assert_eq!(rig.ap.mode(), Px4Mode::AutoLoiter);
    let reason = rig.bridge.take_new_override().expect("override latched");
    assert!(reason.contains("AUTO.LOITER"), "{reason}");
    rig.run(4_500, 9_000, |t| {
        Some(v(-0.3, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10))
    });
    // The references stream (zero-velocity hold is PX4's: not OFFBOARD), but
    // the bridge neither switches mode nor arms again.
    assert!(!rig.setpoints_in(4_500, 9_000).is_empty());
    assert_eq!(rig.commands(MavCmd::MAV_CMD_DO_SET_MODE), 1);
    assert_eq!(rig.commands(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM), 1);
    assert_eq!(rig.bridge.state(), EngagementState::Overridden);
    assert_eq!(rig.ap.mode(), Px4Mode::AutoLoiter);
    assert_eq!(rig.ap.command().setpoint, VelocitySetpoint::ZERO);
    // A restarted bridge with the persisted latch does not either.
    let mut restarted = Rig::new(bench());
    restarted.ap = rig.ap.clone();
    restarted.bridge.restore_override(reason);
    restarted.run(9_000, 14_000, |t| {
        Some(v(-0.3, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10))
    });
    assert_eq!(restarted.commands(MavCmd::MAV_CMD_DO_SET_MODE), 0);
    assert_eq!(restarted.bridge.state(), EngagementState::Overridden);
    // Only the operator's clear starts a new engagement.
    restarted.bridge.clear_override(14_000 * MS);
    restarted.run(14_000, 17_000, |t| {
        Some(v(-0.3, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10))
    });
    assert_eq!(restarted.bridge.state(), EngagementState::Engaged);
    assert_eq!(restarted.ap.mode(), Px4Mode::Offboard);
    assert!((restarted.ap.command().setpoint.velocity_enu_mps[0] + 0.3).abs() < 1e-6);
}

#[test]
fn by_default_the_bridge_never_commands_and_the_pilot_engages() {
    use uam_px4_emu::PilotAction;
    let mut rig = Rig::new(BridgeConfig::default());
    let fly = |t: u64| Some(v(0.2, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10));
    rig.run(0, 500, fly);
    assert_eq!(
        rig.ap.pilot(500 * MS, PilotAction::Arm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    rig.run(500, 1_000, fly);
    // The stream from the planner's references lets PX4 accept the switch.
    assert_eq!(
        rig.ap
            .pilot(1_000 * MS, PilotAction::SetMode(Px4Mode::Offboard)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    rig.run(1_000, 3_000, fly);
    assert_eq!(rig.bridge.state(), EngagementState::Engaged);
    assert!((rig.ap.command().setpoint.velocity_enu_mps[0] - 0.2).abs() < 1e-6);
    // The pilot takes over: back to waiting, and still no command.
    rig.ap
        .pilot(3_000 * MS, PilotAction::SetMode(Px4Mode::Position));
    rig.run(3_000, 8_000, fly);
    assert!(matches!(
        rig.bridge.state(),
        EngagementState::Streaming { .. }
    ));
    assert_eq!(rig.ap.mode(), Px4Mode::Position);
    assert_eq!(rig.commands(MavCmd::MAV_CMD_DO_SET_MODE), 0);
    assert_eq!(rig.commands(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM), 0);
    assert_eq!(rig.bridge.take_new_override(), None);
    // Never armed by anyone: no command either, however long it streams.
    let mut rig = Rig::new(BridgeConfig::default());
    rig.run(0, 10_000, fly);
    assert!(!rig.ap.armed());
    assert_eq!(
        rig.ap.stats().commands,
        4,
        "only the four SET_MESSAGE_INTERVAL requests"
    );
}

#[test]
fn a_reference_stamped_ten_seconds_ahead_neither_latches_nor_keeps_the_stream() {
    let mut rig = Rig::new(bench());
    rig.run(0, 2_000, |t| {
        Some(v(0.5, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10))
    });
    assert_eq!(rig.bridge.state(), EngagementState::Engaged);
    // An independent client publishes one reference stamped 10 s ahead.
    let c = rig.bridge.on_reference(
        2_000 * MS,
        Reference {
            stamp_ns: 12_000 * MS,
            setpoint: v(0.0, 0.0, 0.0, 0.0),
        },
    );
    assert_eq!(
        c,
        Checked::Future {
            ahead_ns: 10_000 * MS
        }
    );
    // The planner's later, correct references are still forwarded.
    rig.run(2_000, 3_000, |t| {
        Some(v(-0.4, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10))
    });
    let late = rig.setpoints_in(2_500, 3_000);
    assert!(late.len() > 40);
    assert!(
        late.iter()
            .all(|(_, sp, src)| sp.velocity_enu_mps[0] == -0.4
                && matches!(src, SetpointSource::Reference { .. }))
    );
    assert!((rig.ap.command().setpoint.velocity_enu_mps[0] + 0.4).abs() < 1e-6);
    let st = rig.bridge.status(3_000 * MS);
    assert_eq!(st.stats.future, 1);
    assert!(st.reference_age_ns.unwrap() < 20 * MS);
    // Only future-stamped references from then on: the stream stops after
    // no_reference (1 s) so that PX4's offboard-loss failsafe takes over.
    let mut b = Bridge::new(bench()).unwrap();
    for t in (0..3_000u64).step_by(10) {
        b.on_reference(
            t * MS,
            Reference {
                stamp_ns: (t + 10_000) * MS,
                setpoint: v(0.3, 0.0, 0.0, 0.0),
            },
        );
        b.poll(t * MS);
    }
    assert!(!b.status(3_000 * MS).streaming);
    assert_eq!(b.status(3_000 * MS).stats.future, 300);
    assert_eq!(b.status(3_000 * MS).stats.forwarded, 0);
}

#[test]
fn an_ack_not_addressed_to_us_or_to_no_request_is_ignored() {
    use uam_mavlink_link::Target;
    use uam_mavlink_link::messages::command_ack;
    let mut b = Bridge::new(BridgeConfig {
        prestream_ns: 0,
        ..bench()
    })
    .unwrap();
    b.on_message(0, &FROM_AP, &px4_heartbeat(Px4Mode::AutoLoiter, false));
    b.on_reference(
        0,
        Reference {
            stamp_ns: 0,
            setpoint: v(0.0, 0.0, 0.0, 0.0),
        },
    );
    b.poll(0);
    assert!(matches!(
        b.state(),
        EngagementState::RequestingOffboard { .. }
    ));
    // PX4 answering a ground station's DO_SET_MODE.
    let to_gcs = Target {
        system: 255,
        component: 190,
    };
    let gcs_ack = command_ack(
        MavCmd::MAV_CMD_DO_SET_MODE,
        MavResult::MAV_RESULT_ACCEPTED,
        to_gcs,
    );
    b.on_message(10 * MS, &FROM_AP, &gcs_ack);
    assert!(matches!(
        b.state(),
        EngagementState::RequestingOffboard { .. }
    ));
    assert_eq!(b.status(10 * MS).stats.foreign_acks, 1);
    // Addressed to us and answering our request: counts.
    let ours = Target {
        system: 1,
        component: 191,
    };
    let ack = command_ack(
        MavCmd::MAV_CMD_DO_SET_MODE,
        MavResult::MAV_RESULT_ACCEPTED,
        ours,
    );
    b.on_message(20 * MS, &FROM_AP, &ack);
    assert!(matches!(b.state(), EngagementState::RequestingArm { .. }));
    // An ARM ack before the arm request went out answers nothing.
    let arm = command_ack(
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        MavResult::MAV_RESULT_ACCEPTED,
        ours,
    );
    b.on_message(20 * MS, &FROM_AP, &arm);
    assert!(matches!(b.state(), EngagementState::RequestingArm { .. }));
    assert_eq!(b.status(20 * MS).engagement.unexpected_acks, 1);
}

#[test]
fn zeros_stream_without_a_planner_but_offboard_is_not_requested() {
    let mut rig = Rig::new(bench());
    rig.run(0, 2_500, |_| None);
    assert_eq!(rig.commands(MavCmd::MAV_CMD_DO_SET_MODE), 0);
    assert_eq!(rig.ap.mode(), Px4Mode::AutoLoiter);
    let zeros = rig.setpoints_in(0, 2_500);
    assert!(
        zeros
            .iter()
            .all(|(_, v, s)| *v == VelocitySetpoint::ZERO && *s == SetpointSource::Hover)
    );
    // 50 Hz for the first second, then the stream stops.
    assert!((50..=52).contains(&zeros.len()), "{}", zeros.len());
    assert_eq!(rig.bridge.state(), EngagementState::NotStreaming);
    // With engage_without_reference the zero stream alone engages.
    let mut rig = Rig::new(BridgeConfig {
        engage_without_reference: true,
        stop_streaming_after_ns: 5_000 * MS,
        ..bench()
    });
    rig.run(0, 2_000, |_| None);
    assert_eq!(rig.bridge.state(), EngagementState::Engaged);
    assert_eq!(rig.ap.command().setpoint, VelocitySetpoint::ZERO);
}

#[test]
fn references_are_checked_again() {
    let mut b = Bridge::new(BridgeConfig::default()).unwrap();
    // Armed in OFFBOARD, so that references are forwarded.
    b.on_message(0, &FROM_AP, &px4_heartbeat(Px4Mode::Offboard, true));
    assert_eq!(
        b.on_reference(
            0,
            Reference {
                stamp_ns: 0,
                setpoint: v(f64::NAN, 0.0, 0.0, 0.0)
            }
        ),
        Checked::Rejected
    );
    assert!(matches!(
        b.on_reference(
            0,
            Reference {
                stamp_ns: 0,
                setpoint: v(9.0, 0.0, 0.0, 0.0)
            }
        ),
        Checked::Clamped(_)
    ));
    let sent: Vec<_> = b
        .poll(MS)
        .into_iter()
        .filter_map(|a| match a {
            Action::SendSetpoint { setpoint, .. } => Some(setpoint),
            Action::Send(_) => None,
        })
        .collect();
    assert_eq!(sent, [v(1.0, 0.0, 0.0, 0.0)]);
    // An older sample does not replace a newer one.
    b.on_reference(
        2 * MS,
        Reference {
            stamp_ns: 0,
            setpoint: v(0.2, 0.0, 0.0, 0.0),
        },
    );
    b.on_reference(
        2 * MS,
        Reference {
            stamp_ns: MS / 2,
            setpoint: v(0.3, 0.0, 0.0, 0.0),
        },
    );
    let s = b.status(2 * MS);
    assert_eq!(
        (s.stats.rejected, s.stats.clamped, s.stats.references),
        (1, 1, 2)
    );
    assert_eq!(s.reference_age_ns, Some(2 * MS - MS / 2));
}

#[test]
fn foreign_messages_are_ignored_and_a_lost_autopilot_is_flagged() {
    let mut b = Bridge::new(BridgeConfig::default()).unwrap();
    b.poll(0);
    assert!(b.autopilot().lost, "no heartbeat yet");
    let gcs = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    b.on_message(0, &gcs, &px4_heartbeat(Px4Mode::Offboard, true));
    assert!(b.autopilot().heartbeat.is_none());
    assert_eq!(b.status(0).stats.foreign, 1);
    b.on_message(
        10 * MS,
        &FROM_AP,
        &px4_heartbeat(Px4Mode::AutoLoiter, false),
    );
    b.poll(10 * MS);
    assert!(!b.autopilot().lost);
    b.poll(3_010 * MS);
    assert!(!b.autopilot().lost);
    b.poll(3_011 * MS);
    assert!(b.autopilot().lost);
    assert!(b.status(3_011 * MS).autopilot_lost);
    assert_eq!(b.status(3_011 * MS).stats.autopilot_lost, 1);
}

#[test]
fn stream_requests_are_bounded_and_repeated_after_reconnect() {
    let mut b = Bridge::new(BridgeConfig::default()).unwrap();
    b.on_message(0, &FROM_AP, &px4_heartbeat(Px4Mode::AutoLoiter, false));
    let mut requests = 0;
    // No ACKs at all: each of the 4 streams is tried 3 times.
    for t in (0..6_000).step_by(10) {
        if t % 1_000 == 0 {
            b.on_message(t * MS, &FROM_AP, &px4_heartbeat(Px4Mode::AutoLoiter, false));
        }
        requests += b
            .poll(t * MS)
            .iter()
            .filter(|a| matches!(a.message(), MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL))
            .count();
    }
    assert_eq!(requests, 12);
    // Lost for > 3 s, then back: asked again.
    b.poll(9_000 * MS);
    assert!(b.autopilot().lost);
    b.on_message(
        9_001 * MS,
        &FROM_AP,
        &px4_heartbeat(Px4Mode::AutoLoiter, false),
    );
    let again = b.poll(9_001 * MS);
    assert!(again.iter().any(|a| matches!(a.message(), MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL)));
}

#[test]
fn invalid_configurations_are_refused() {
    let bad = [
        BridgeConfig {
            setpoint_period_ns: 200 * MS,
            ..BridgeConfig::default()
        },
        BridgeConfig {
            stop_streaming_after_ns: 50 * MS,
            ..BridgeConfig::default()
        },
        BridgeConfig {
            command_timeout_ns: 0,
            ..BridgeConfig::default()
        },
        BridgeConfig {
            limits: uam_mavlink_bridge::VelocityLimits {
                yaw_rate_radps: [0.1, 0.5],
                ..Default::default()
            },
            ..BridgeConfig::default()
        },
        BridgeConfig {
            streams: vec![(30, f64::NAN)],
            ..BridgeConfig::default()
        },
    ];
    for c in bad {
        assert!(Bridge::new(c).is_err());
    }
    assert_eq!(uam_mavlink_bridge::ns_of_ms(100.0), Some(100 * MS));
    assert_eq!(uam_mavlink_bridge::ns_of_ms(-1.0), None);
}

#[test]
fn accepted_mode_switch_and_arming_are_reported_before_the_next_heartbeat() {
    // The autopilot's heartbeat comes at 1 Hz; `autopilot/state` must not
    // say "not in offboard" for up to a second after the autopilot accepted.
    let mut rig = Rig::new(bench());
    let mut engaged_at = None;
    for t in 0..3_000 {
        rig.run(t, t + 1, |t| {
            Some(v(0.0, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10))
        });
        if rig.bridge.state() == EngagementState::Engaged {
            engaged_at = Some(t);
            break;
        }
    }
    let t = engaged_at.expect("engaged within 3 s");
    assert_ne!(t % 1_000, 0, "engaged between two heartbeats");
    let hb = rig.bridge.autopilot().heartbeat.expect("a heartbeat").value;
    assert!(
        hb.armed && hb.mode == Px4Mode::Offboard,
        "at {t} ms: {hb:?}"
    );
    assert_eq!(rig.ap.mode(), Px4Mode::Offboard);
    // The next real heartbeat agrees.
    let next = (t / 1_000 + 1) * 1_000;
    rig.run(t + 1, next + 100, |t| {
        Some(v(0.0, 0.0, 0.0, 0.0)).filter(|_| t.is_multiple_of(10))
    });
    let hb = rig.bridge.autopilot().heartbeat.unwrap();
    assert!(hb.rx_ns >= next * MS && hb.value.armed && hb.value.mode == Px4Mode::Offboard);
}
