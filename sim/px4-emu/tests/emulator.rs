//! The PX4-like state machine, driven with explicit times (no sockets).

use uam_mavlink_link::mavlink::dialects::common::{MavCmd, MavResult};
use uam_mavlink_link::messages::{
    arm_disarm, message_id, set_message_interval, set_mode, velocity_setpoint,
};
use uam_mavlink_link::telemetry::{Telemetry, parse_telemetry};
use uam_mavlink_link::{MavHeader, MavMessage, Px4Mode, Target, VelocitySetpoint};
use uam_px4_emu::{EmulatorConfig, PlantState, Px4Emulator};

const MS: u64 = 1_000_000;
const GCS: MavHeader = MavHeader {
    system_id: 1,
    component_id: 191,
    sequence: 0,
};

fn ack(replies: &[MavMessage]) -> (MavCmd, MavResult) {
    match replies {
        [MavMessage::COMMAND_ACK(a)] => (a.command, a.result),
        other => panic!("expected one ack, got {other:?}"),
    }
}

fn sp(vx: f64) -> MavMessage {
    velocity_setpoint(
        0,
        Target::default(),
        &VelocitySetpoint {
            velocity_enu_mps: [vx, -0.5, 0.25],
            yaw_rate_radps: 0.1,
        },
    )
}

/// Feeds setpoints every `period` ms from `from` to `to` ms.
fn stream(ap: &mut Px4Emulator, from: u64, to: u64, period: u64) {
    let mut t = from;
    while t <= to {
        assert!(ap.handle(t * MS, &GCS, &sp(1.0)).is_empty());
        t += period;
    }
}

#[test]
fn offboard_needs_a_setpoint_within_com_of_loss_t_not_a_rate() {
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    let offboard = set_mode(Target::default(), Px4Mode::Offboard);
    assert_eq!(
        ack(&ap.handle(0, &GCS, &offboard)),
        (
            MavCmd::MAV_CMD_DO_SET_MODE,
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
        )
    );
    // One setpoint (MAVSDK sends one before `offboard.start()`): accepted
    // until COM_OF_LOSS_T (1 s) after it, as PX4's offboardCheck.
    stream(&mut ap, 100, 100, 1);
    assert_eq!(
        ack(&ap.handle(1_099 * MS, &GCS, &offboard)).1,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(ap.mode(), Px4Mode::Offboard);
    // Out and back in: at exactly COM_OF_LOSS_T the signal is gone.
    ap.handle(
        1_099 * MS,
        &GCS,
        &set_mode(Target::default(), Px4Mode::Position),
    );
    assert_eq!(
        ack(&ap.handle(1_100 * MS, &GCS, &offboard)).1,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
    );
    assert_eq!(ap.mode(), Px4Mode::Position);
    assert_eq!(ap.stats().offboard_refusals, 2);
}

#[test]
fn offboard_accepted_when_streaming_then_arm_moves_plant_then_loss_holds() {
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    stream(&mut ap, 0, 1_000, 100);
    let r = ap.handle(
        1_000 * MS,
        &GCS,
        &set_mode(Target::default(), Px4Mode::Offboard),
    );
    assert_eq!(ack(&r).1, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(ap.mode(), Px4Mode::Offboard);
    // Disarmed: zero velocity even in OFFBOARD.
    assert_eq!(ap.command().setpoint, VelocitySetpoint::ZERO);
    let r = ap.handle(1_010 * MS, &GCS, &arm_disarm(Target::default(), true));
    assert_eq!(
        ack(&r),
        (
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_ACCEPTED
        )
    );
    let cmd = ap.command();
    assert!(cmd.armed);
    let v = cmd.setpoint.velocity_enu_mps;
    assert!((v[0] - 1.0).abs() < 1e-6 && (v[1] + 0.5).abs() < 1e-6 && (v[2] - 0.25).abs() < 1e-6);
    assert!((cmd.setpoint.yaw_rate_radps - 0.1).abs() < 1e-6);
    // Last setpoint at 1000 ms: still OFFBOARD at 1999 ms, out at 2000 ms
    // (COM_OF_LOSS_T). COM_OBL_RC_ACT 0 (Position) without a manual control
    // signal falls through Altitude and Stabilized to Hold.
    ap.tick(1_999 * MS, &PlantState::default());
    assert_eq!(ap.mode(), Px4Mode::Offboard);
    ap.tick(2_000 * MS, &PlantState::default());
    assert_eq!(ap.mode(), Px4Mode::AutoLoiter);
    assert_eq!(ap.command().setpoint, VelocitySetpoint::ZERO);
    assert!(ap.command().armed);
    assert_eq!(ap.stats().offboard_losses, 1);
}

#[test]
fn heartbeat_at_one_hertz_reports_mode_and_armed() {
    let mut ap = Px4Emulator::new(EmulatorConfig {
        local_position_rate_hz: 0.0,
        attitude_rate_hz: 0.0,
        ..EmulatorConfig::no_ev_needed()
    });
    let mut beats = Vec::new();
    for t in (0..=3_000).step_by(10) {
        for m in ap.tick(t * MS, &PlantState::default()) {
            if let Some(Telemetry::Heartbeat(h)) = parse_telemetry(&m) {
                beats.push((t, h.mode, h.armed));
            }
        }
        if t == 1_500 {
            ap.handle(t * MS, &GCS, &arm_disarm(Target::default(), true));
        }
    }
    assert_eq!(
        beats,
        vec![
            (0, Px4Mode::AutoLoiter, false),
            (1_000, Px4Mode::AutoLoiter, false),
            (2_000, Px4Mode::AutoLoiter, true),
            (3_000, Px4Mode::AutoLoiter, true),
        ]
    );
}

fn count(ap: &mut Px4Emulator, id: u32, from_ms: u64, to_ms: u64) -> usize {
    let mut n = 0;
    for t in from_ms..to_ms {
        n += ap
            .tick(t * MS, &PlantState::default())
            .iter()
            .filter(|m| uam_mavlink_link::mavlink::Message::message_id(*m) == id)
            .count();
    }
    n
}

#[test]
fn streams_follow_set_message_interval() {
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    assert_eq!(count(&mut ap, message_id::LOCAL_POSITION_NED, 0, 1_000), 50);
    assert_eq!(
        count(&mut ap, message_id::ATTITUDE_QUATERNION, 1_000, 2_000),
        0
    );
    let t = Target::default();
    let r = ap.handle(
        2_000 * MS,
        &GCS,
        &set_message_interval(t, message_id::ATTITUDE, 10_000),
    );
    assert_eq!(
        ack(&r),
        (
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavResult::MAV_RESULT_ACCEPTED
        )
    );
    ap.handle(
        2_000 * MS,
        &GCS,
        &set_message_interval(t, message_id::ATTITUDE_QUATERNION, 40_000),
    );
    ap.handle(
        2_000 * MS,
        &GCS,
        &set_message_interval(t, message_id::LOCAL_POSITION_NED, -1),
    );
    assert_eq!(ap.stream_period_ns(message_id::ATTITUDE), Some(10 * MS));
    let mut ap2 = ap.clone();
    assert_eq!(count(&mut ap, message_id::ATTITUDE, 2_000, 3_000), 100);
    assert_eq!(
        count(&mut ap2, message_id::ATTITUDE_QUATERNION, 2_000, 3_000),
        25
    );
    assert_eq!(
        count(&mut ap2, message_id::LOCAL_POSITION_NED, 3_000, 4_000),
        0
    );
    // As PX4: an id that is no stream, and the heartbeat, fail.
    let r = ap.handle(0, &GCS, &set_message_interval(t, 12_345, 1_000));
    assert_eq!(ack(&r).1, MavResult::MAV_RESULT_FAILED);
    let r = ap.handle(
        0,
        &GCS,
        &set_message_interval(t, message_id::HEARTBEAT, 100_000),
    );
    assert_eq!(ack(&r).1, MavResult::MAV_RESULT_FAILED);
    assert_eq!(count(&mut ap, message_id::HEARTBEAT, 4_000, 6_000), 2);
}

/// The modes of the CURRENT_MODE messages sent in `[from, to)` ms, with their times.
fn current_modes(ap: &mut Px4Emulator, from_ms: u64, to_ms: u64) -> Vec<(u64, Px4Mode)> {
    let mut out = Vec::new();
    for t in from_ms..to_ms {
        for m in ap.tick(t * MS, &PlantState::default()) {
            if let Some(Telemetry::CurrentMode(c)) = parse_telemetry(&m) {
                out.push((t, c.mode));
            }
        }
    }
    out
}

#[test]
fn current_mode_goes_out_on_a_mode_change_at_the_requested_rate_and_at_2_hz_otherwise() {
    use uam_px4_emu::PilotAction;
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    // PX4's default: 0.5 Hz.
    assert_eq!(current_modes(&mut ap, 0, 4_000).len(), 2);
    let t = Target::default();
    let r = ap.handle(
        4_000 * MS,
        &GCS,
        &set_message_interval(t, message_id::CURRENT_MODE, 20_000),
    );
    assert_eq!(ack(&r).1, MavResult::MAV_RESULT_ACCEPTED);
    // Without a change, as often as vehicle_status is published (2 Hz).
    let quiet = current_modes(&mut ap, 4_000, 5_000);
    assert_eq!(quiet.len(), 2, "{quiet:?}");
    // A pilot's switch goes out at the next 20 ms slot.
    stream(&mut ap, 5_000, 6_000, 20);
    assert_eq!(
        ap.pilot(6_005 * MS, PilotAction::SetMode(Px4Mode::Position)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(ap.mode_announced_ns(), None, "not on the link yet");
    let after = current_modes(&mut ap, 6_005, 6_100);
    let (at, mode) = after[0];
    assert_eq!(mode, Px4Mode::Position);
    assert!(at <= 6_025, "announced at {at} ms");
    assert_eq!(ap.mode_announced_ns(), Some(at * MS));
    assert_eq!(after.len(), 1, "{after:?}");
}

#[test]
fn commands_for_other_systems_and_bad_setpoints_are_ignored() {
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    let other = Target {
        system: 7,
        component: 1,
    };
    assert!(ap.handle(0, &GCS, &arm_disarm(other, true)).is_empty());
    assert!(!ap.armed());
    let mut bad = sp(f64::NAN);
    assert!(ap.handle(0, &GCS, &bad).is_empty());
    if let MavMessage::SET_POSITION_TARGET_LOCAL_NED(d) = &mut bad {
        d.vx = 1.0;
        d.target_system = 7;
    }
    assert!(ap.handle(0, &GCS, &bad).is_empty());
    assert_eq!(ap.stats().setpoints, 0);
    assert_eq!(ap.stats().setpoints_ignored, 2);
    // Unknown modes are denied, known ones accepted.
    let r = ap.handle(
        0,
        &GCS,
        &set_mode(Target::default(), Px4Mode::Other { main: 9, sub: 9 }),
    );
    assert_eq!(ack(&r).1, MavResult::MAV_RESULT_DENIED);
    let r = ap.handle(0, &GCS, &set_mode(Target::default(), Px4Mode::Position));
    assert_eq!(ack(&r).1, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(ap.mode(), Px4Mode::Position);
}

#[test]
fn acks_are_addressed_to_the_sender_of_the_command() {
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    let other = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    for (from, to) in [(GCS, (1, 191)), (other, (255, 190))] {
        let r = ap.handle(0, &from, &arm_disarm(Target::default(), false));
        let [MavMessage::COMMAND_ACK(a)] = r.as_slice() else {
            panic!("{r:?}")
        };
        assert_eq!((a.target_system, a.target_component), to);
        let Some(Telemetry::CommandAck(parsed)) = parse_telemetry(&r[0]) else {
            panic!()
        };
        assert!(parsed.is_for(to.0, to.1));
        assert!(!parsed.is_for(to.0, to.1.wrapping_add(1)));
    }
}

#[test]
fn the_pilot_arms_and_switches_modes_with_px4s_checks() {
    use uam_px4_emu::PilotAction;
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    // Arming in hold is the pilot's call.
    assert_eq!(
        ap.pilot(0, PilotAction::Arm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert!(ap.armed());
    // OFFBOARD without a setpoint stream is refused, as PX4 does.
    assert_eq!(
        ap.pilot(100 * MS, PilotAction::SetMode(Px4Mode::Offboard)),
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
    );
    assert_eq!(ap.mode(), Px4Mode::AutoLoiter);
    // With the companion streaming, the switch is accepted and the setpoint flies.
    stream(&mut ap, 200, 1_200, 20);
    assert_eq!(
        ap.pilot(1_200 * MS, PilotAction::SetMode(Px4Mode::Offboard)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(ap.command().setpoint.velocity_enu_mps[0], 1.0);
    // Takeover: POSCTL, zero velocity to the plant.
    assert_eq!(
        ap.pilot(1_210 * MS, PilotAction::SetMode(Px4Mode::Position)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(ap.command().setpoint, VelocitySetpoint::ZERO);
    assert_eq!(
        ap.pilot(1_220 * MS, PilotAction::Disarm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert!(!ap.armed());
    assert_eq!(
        (ap.stats().pilot_actions, ap.stats().pilot_refusals),
        (4, 1)
    );
    // No COMMAND_LONG was involved.
    assert_eq!(ap.stats().commands, 0);
}

#[test]
#[allow(deprecated)] // SET_MODE: superseded, still sent by ground stations
fn arm_and_mode_requests_on_the_link_are_counted_and_set_mode_is_taken_as_px4_does() {
    use uam_mavlink_link::mavlink::dialects::common::{MavModeFlag, SET_MODE_DATA};
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    ap.handle(0, &GCS, &arm_disarm(Target::default(), true));
    ap.handle(MS, &GCS, &set_mode(Target::default(), Px4Mode::Position));
    assert_eq!(ap.mode(), Px4Mode::Position);
    // SET_MODE with a custom mode: applied (PX4 makes a DO_SET_MODE of it), no ACK.
    let msg = MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: Px4Mode::AutoLoiter.to_custom_mode(),
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    });
    assert!(ap.handle(2 * MS, &GCS, &msg).is_empty());
    assert_eq!(ap.mode(), Px4Mode::AutoLoiter);
    // Addressed to another vehicle: neither applied nor counted.
    let other = MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: Px4Mode::Position.to_custom_mode(),
        target_system: 7,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    });
    ap.handle(3 * MS, &GCS, &other);
    assert_eq!(ap.mode(), Px4Mode::AutoLoiter);
    // A stream-rate request is a command but no arm or mode request; the
    // pilot's switches do not come over the link.
    ap.handle(
        4 * MS,
        &GCS,
        &set_message_interval(Target::default(), message_id::ODOMETRY, 100_000),
    );
    ap.pilot(5 * MS, uam_px4_emu::PilotAction::SetMode(Px4Mode::Position));
    assert_eq!(ap.stats().mode_commands, 3);
    assert_eq!(ap.stats().commands, 3);
}

#[test]
fn the_last_setpoint_on_the_wire_is_kept_in_enu_with_its_time_whatever_the_mode() {
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    assert_eq!(ap.last_setpoint(), None);
    ap.handle(250 * MS, &GCS, &sp(0.75));
    let (t, s) = ap.last_setpoint().expect("a setpoint");
    assert_eq!(t, 250 * MS);
    assert!((s.velocity_enu_mps[0] - 0.75).abs() < 1e-6, "{s:?}");
    assert!((s.velocity_enu_mps[1] + 0.5).abs() < 1e-6, "{s:?}");
    assert!((s.velocity_enu_mps[2] - 0.25).abs() < 1e-6, "{s:?}");
    assert!((s.yaw_rate_radps - 0.1).abs() < 1e-6, "{s:?}");
    // Not OFFBOARD: the plant gets zero, but the wire setpoint is what arrived.
    assert_eq!(ap.command().setpoint, VelocitySetpoint::ZERO);
}

#[test]
fn a_failsafe_leaves_offboard_for_hold_on_its_own() {
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    stream(&mut ap, 0, 1_000, 100);
    ap.handle(
        1_000 * MS,
        &GCS,
        &set_mode(Target::default(), Px4Mode::Offboard),
    );
    ap.handle(1_000 * MS, &GCS, &arm_disarm(Target::default(), true));
    assert_eq!(ap.mode(), Px4Mode::Offboard);
    ap.failsafe(1_050 * MS);
    assert_eq!(ap.mode(), Px4Mode::AutoLoiter);
    assert!(ap.armed(), "a hold keeps the motors running");
    assert_eq!(ap.command().setpoint, VelocitySetpoint::ZERO);
    assert_eq!(ap.stats().failsafes, 1);
    assert_eq!(ap.stats().offboard_losses, 0);
}

/// Streams, engages and arms, then stops the setpoints at 1 s; the mode and
/// armed flag after COM_OF_LOSS_T.
fn after_loss(config: EmulatorConfig) -> (Px4Mode, bool, u64) {
    let mut ap = Px4Emulator::new(config);
    stream(&mut ap, 0, 1_000, 100);
    ap.handle(
        1_000 * MS,
        &GCS,
        &set_mode(Target::default(), Px4Mode::Offboard),
    );
    ap.handle(1_000 * MS, &GCS, &arm_disarm(Target::default(), true));
    assert_eq!(ap.mode(), Px4Mode::Offboard);
    ap.tick(2_100 * MS, &PlantState::default());
    (ap.mode(), ap.armed(), ap.stats().offboard_losses)
}

#[test]
fn the_offboard_loss_action_is_com_obl_rc_act_with_px4s_fall_through() {
    use uam_px4_emu::OffboardLossAction as A;
    let cfg = |action, manual_control| EmulatorConfig {
        offboard_loss_action: action,
        manual_control,
        ..EmulatorConfig::no_ev_needed()
    };
    // PX4's default, 0 (Position): with an RC Position mode, without one Hold.
    assert_eq!(A::default(), A::Position);
    assert_eq!(
        after_loss(cfg(A::Position, true)),
        (Px4Mode::Position, true, 1)
    );
    assert_eq!(
        after_loss(cfg(A::Position, false)),
        (Px4Mode::AutoLoiter, true, 1)
    );
    assert_eq!(
        after_loss(cfg(A::Altitude, true)),
        (Px4Mode::Altitude, true, 1)
    );
    assert_eq!(
        after_loss(cfg(A::Stabilized, true)),
        (Px4Mode::Stabilized, true, 1)
    );
    assert_eq!(
        after_loss(cfg(A::Return, false)),
        (Px4Mode::AutoRtl, true, 1)
    );
    assert_eq!(
        after_loss(cfg(A::Land, false)),
        (Px4Mode::AutoLand, true, 1)
    );
    assert_eq!(
        after_loss(cfg(A::Hold, true)),
        (Px4Mode::AutoLoiter, true, 1)
    );
    let (_, armed, _) = after_loss(cfg(A::Disarm, false));
    assert!(!armed);
    let (_, armed, _) = after_loss(cfg(A::Terminate, true));
    assert!(!armed, "flight termination stops the motors");
    for v in 0..8 {
        assert_eq!(A::from_param(v).param(), v);
    }
    assert_eq!(A::from_param(42), A::Position);
}

/// The landed states of the EXTENDED_SYS_STATE messages sent in `[from, to)`
/// ms with the vehicle at `up_m` (ENU height), with their times.
fn landed_states(
    ap: &mut Px4Emulator,
    from_ms: u64,
    to_ms: u64,
    up_m: f64,
) -> Vec<(
    u64,
    uam_mavlink_link::mavlink::dialects::common::MavLandedState,
)> {
    let plant = PlantState {
        position_enu_m: [0.0, 0.0, up_m],
        ..PlantState::default()
    };
    let mut out = Vec::new();
    for t in from_ms..to_ms {
        for m in ap.tick(t * MS, &plant) {
            if let MavMessage::EXTENDED_SYS_STATE(e) = m {
                out.push((t, e.landed_state));
            }
        }
    }
    out
}

#[test]
fn the_landed_state_follows_the_vehicle_at_the_requested_rate() {
    use uam_mavlink_link::mavlink::dialects::common::MavLandedState as L;
    use uam_px4_emu::PilotAction;
    let only = |v: &[(u64, L)], want: L| v.iter().all(|&(_, l)| l == want);
    let mut ap = Px4Emulator::new(EmulatorConfig::no_ev_needed());
    // PX4's default on a normal link: 1 Hz; disarmed is on the ground.
    let s = landed_states(&mut ap, 0, 2_000, 1.0);
    assert_eq!(s.len(), 2, "{s:?}");
    assert!(only(&s, L::MAV_LANDED_STATE_ON_GROUND), "{s:?}");
    // The bridge's request: 5 Hz.
    let r = ap.handle(
        2_000 * MS,
        &GCS,
        &set_message_interval(Target::default(), message_id::EXTENDED_SYS_STATE, 200_000),
    );
    assert_eq!(ack(&r).1, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(
        ap.stream_period_ns(message_id::EXTENDED_SYS_STATE),
        Some(200 * MS)
    );
    let s = landed_states(&mut ap, 2_000, 3_000, 1.0);
    assert_eq!(s.len(), 5, "{s:?}");
    // Armed in OFFBOARD, flying: in the air.
    assert_eq!(
        ap.pilot(3_000 * MS, PilotAction::Arm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    stream(&mut ap, 3_000, 3_100, 20);
    assert_eq!(
        ap.pilot(3_100 * MS, PilotAction::SetMode(Px4Mode::Offboard)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let mut s = Vec::new();
    for k in 0..5 {
        stream(&mut ap, 3_100 + 200 * k, 3_300 + 200 * k, 20);
        s.extend(landed_states(
            &mut ap,
            3_100 + 200 * k,
            3_300 + 200 * k,
            2.0,
        ));
    }
    assert!(s.len() >= 5, "{s:?}");
    assert!(only(&s, L::MAV_LANDED_STATE_IN_AIR), "{s:?}");
    // AUTO.LAND above home (1 m, where it armed): landing.
    assert_eq!(
        ap.pilot(4_100 * MS, PilotAction::SetMode(Px4Mode::AutoLand)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let s = landed_states(&mut ap, 4_100, 5_000, 1.5);
    assert!(
        !s.is_empty() && only(&s, L::MAV_LANDED_STATE_LANDING),
        "{s:?}"
    );
    // Touched down at 5 s: still landing until the land detector's 1 s,
    // then on the ground while armed; disarmed 2 s after touchdown.
    let s = landed_states(&mut ap, 5_000, 5_990, 1.0);
    assert!(only(&s, L::MAV_LANDED_STATE_LANDING), "{s:?}");
    let s = landed_states(&mut ap, 6_010, 6_990, 1.0);
    assert!(ap.armed());
    assert!(
        !s.is_empty() && only(&s, L::MAV_LANDED_STATE_ON_GROUND),
        "{s:?}"
    );
    let s = landed_states(&mut ap, 7_010, 8_000, 1.0);
    assert!(!ap.armed());
    assert!(
        !s.is_empty() && only(&s, L::MAV_LANDED_STATE_ON_GROUND),
        "{s:?}"
    );
    // Armed again in the air, then the pilot disarms: on the ground at once.
    assert_eq!(
        ap.pilot(8_000 * MS, PilotAction::SetMode(Px4Mode::AutoLoiter)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        ap.pilot(8_000 * MS, PilotAction::Arm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let s = landed_states(&mut ap, 8_000, 8_500, 1.5);
    assert!(
        !s.is_empty() && only(&s, L::MAV_LANDED_STATE_IN_AIR),
        "{s:?}"
    );
    assert_eq!(
        ap.pilot(8_500 * MS, PilotAction::Disarm),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let s = landed_states(&mut ap, 8_500, 9_000, 1.5);
    assert!(
        !s.is_empty() && only(&s, L::MAV_LANDED_STATE_ON_GROUND),
        "{s:?}"
    );
}
