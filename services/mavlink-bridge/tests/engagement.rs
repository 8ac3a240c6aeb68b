//! Every transition of the offboard engagement state machine.

use uam_mavlink_bridge::{Engagement, EngagementConfig, EngagementState as S};
use uam_mavlink_link::mavlink::dialects::common::{MavCmd, MavMessage, MavResult};
use uam_mavlink_link::messages::px4_heartbeat;
use uam_mavlink_link::telemetry::{CommandAck, Heartbeat, Telemetry, parse_telemetry};
use uam_mavlink_link::{Px4Mode, Target};

const MS: u64 = 1_000_000;

/// Bench settings: the bridge asks for OFFBOARD, and arms when `arm`.
fn cfg(arm: bool) -> EngagementConfig {
    EngagementConfig {
        target: Target::default(),
        request_offboard: true,
        request_arm: arm,
        prestream_ns: 1_000 * MS,
        command_timeout_ns: 500 * MS,
        retry_interval_ns: 300 * MS,
    }
}

fn hb(mode: Px4Mode, armed: bool) -> Heartbeat {
    match parse_telemetry(&px4_heartbeat(mode, armed)) {
        Some(Telemetry::Heartbeat(h)) => h,
        _ => unreachable!(),
    }
}

fn ack(command: MavCmd, result: MavResult) -> CommandAck {
    CommandAck {
        command,
        result,
        target_system: 1,
        target_component: 191,
    }
}

fn command_of(m: Option<MavMessage>) -> Option<(MavCmd, f32, f32)> {
    match m {
        Some(MavMessage::COMMAND_LONG(c)) => Some((c.command, c.param1, c.param2)),
        None => None,
        Some(other) => panic!("unexpected {other:?}"),
    }
}

const SET_OFFBOARD: Option<(MavCmd, f32, f32)> = Some((MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 6.0));
const ARM: Option<(MavCmd, f32, f32)> = Some((MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0));

/// Streaming from t = 0 with a hold-mode autopilot, then at 1 s the OFFBOARD request.
fn requesting_offboard(arm: bool) -> Engagement {
    let mut e = Engagement::new(cfg(arm));
    e.set_streaming(0, true);
    e.on_heartbeat(0, &hb(Px4Mode::AutoLoiter, false));
    assert_eq!(command_of(e.poll(1_000 * MS)), SET_OFFBOARD);
    e
}

fn requesting_arm() -> Engagement {
    let mut e = requesting_offboard(true);
    e.on_ack(
        1_010 * MS,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    assert_eq!(command_of(e.poll(1_010 * MS)), ARM);
    e
}

fn engaged() -> Engagement {
    let mut e = requesting_arm();
    e.on_ack(
        1_020 * MS,
        &ack(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_ACCEPTED,
        ),
    );
    assert_eq!(e.state(), S::Engaged);
    e
}

#[test]
fn not_streaming_to_streaming_and_prestream_wait() {
    let mut e = Engagement::new(cfg(true));
    assert_eq!(e.state(), S::NotStreaming);
    assert_eq!(e.poll(0), None);
    e.set_streaming(5, true);
    assert_eq!(e.state(), S::Streaming { since_ns: 5 });
    // Streaming again does not restart the prestream clock.
    e.set_streaming(50, true);
    assert_eq!(e.state(), S::Streaming { since_ns: 5 });
    // Prestream elapsed but no autopilot seen yet: keep waiting.
    assert_eq!(e.poll(2_000 * MS), None);
    e.on_heartbeat(2_000 * MS, &hb(Px4Mode::Position, false));
    assert_eq!(command_of(e.poll(2_000 * MS)), SET_OFFBOARD);
}

#[test]
fn streaming_to_requesting_offboard_after_prestream() {
    let mut e = Engagement::new(cfg(true));
    e.set_streaming(0, true);
    e.on_heartbeat(0, &hb(Px4Mode::AutoLoiter, false));
    assert_eq!(e.poll(999 * MS), None);
    assert_eq!(command_of(e.poll(1_000 * MS)), SET_OFFBOARD);
    assert!(matches!(
        e.state(),
        S::RequestingOffboard { attempt: 1, .. }
    ));
    assert_eq!(e.stats().offboard_requests, 1);
    // No duplicate before the timeout.
    assert_eq!(e.poll(1_200 * MS), None);
}

#[test]
fn lost_autopilot_blocks_the_request() {
    let mut e = Engagement::new(cfg(true));
    e.set_streaming(0, true);
    e.on_heartbeat(0, &hb(Px4Mode::AutoLoiter, false));
    e.set_autopilot_alive(false);
    assert_eq!(e.poll(1_500 * MS), None);
    assert_eq!(e.state(), S::Streaming { since_ns: 0 });
}

#[test]
fn autopilot_already_offboard_skips_the_mode_request() {
    let mut e = Engagement::new(cfg(true));
    e.set_streaming(0, true);
    e.on_heartbeat(0, &hb(Px4Mode::Offboard, false));
    assert_eq!(command_of(e.poll(1_000 * MS)), ARM);
    assert!(matches!(e.state(), S::RequestingArm { attempt: 1, .. }));
    // Without arming: OFFBOARD but disarmed is not engaged; the pilot arms.
    let mut e = Engagement::new(cfg(false));
    e.set_streaming(0, true);
    e.on_heartbeat(0, &hb(Px4Mode::Offboard, false));
    assert_eq!(e.poll(1_000 * MS), None);
    assert_eq!(e.state(), S::Streaming { since_ns: 0 });
    e.on_heartbeat(1_100 * MS, &hb(Px4Mode::Offboard, true));
    assert_eq!(e.state(), S::Engaged);
}

#[test]
fn offboard_request_resent_after_timeout() {
    let mut e = requesting_offboard(true);
    assert_eq!(e.poll(1_499 * MS), None);
    assert_eq!(command_of(e.poll(1_500 * MS)), SET_OFFBOARD);
    assert!(matches!(
        e.state(),
        S::RequestingOffboard { attempt: 2, .. }
    ));
    assert_eq!(e.stats().timeouts, 1);
}

#[test]
fn offboard_refused_then_retried_after_the_interval() {
    for result in [
        MavResult::MAV_RESULT_DENIED,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        MavResult::MAV_RESULT_FAILED,
    ] {
        let mut e = requesting_offboard(true);
        e.on_ack(1_100 * MS, &ack(MavCmd::MAV_CMD_DO_SET_MODE, result));
        assert!(
            matches!(e.state(), S::RequestingOffboard { attempt: 1, retry_at_ns } if retry_at_ns == 1_400 * MS)
        );
        assert_eq!(e.poll(1_399 * MS), None);
        assert_eq!(command_of(e.poll(1_400 * MS)), SET_OFFBOARD);
        assert_eq!(e.stats().refusals, 1);
        assert_eq!(e.stats().timeouts, 0, "a refusal is not a timeout");
    }
}

#[test]
fn offboard_in_progress_extends_the_wait() {
    let mut e = requesting_offboard(true);
    e.on_ack(
        1_400 * MS,
        &ack(
            MavCmd::MAV_CMD_DO_SET_MODE,
            MavResult::MAV_RESULT_IN_PROGRESS,
        ),
    );
    assert_eq!(e.poll(1_600 * MS), None);
    assert_eq!(command_of(e.poll(1_900 * MS)), SET_OFFBOARD);
}

#[test]
fn offboard_accepted_to_arming_or_engaged() {
    let e = requesting_arm();
    assert!(matches!(e.state(), S::RequestingArm { attempt: 1, .. }));
    assert_eq!(e.stats().arm_requests, 1);
    // OFFBOARD without arming: waiting for the pilot to arm, no command.
    let mut e = requesting_offboard(false);
    e.on_ack(
        1_010 * MS,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    assert!(matches!(e.state(), S::Streaming { .. }));
    assert_eq!(e.poll(5_020 * MS), None);
    // Already armed (by the pilot): no arm request.
    let mut e = requesting_offboard(true);
    e.on_heartbeat(1_005 * MS, &hb(Px4Mode::AutoLoiter, true));
    e.on_ack(
        1_010 * MS,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    assert_eq!(e.state(), S::Engaged);
}

#[test]
fn offboard_seen_in_heartbeat_when_the_ack_is_lost() {
    let mut e = requesting_offboard(true);
    e.on_heartbeat(1_300 * MS, &hb(Px4Mode::Offboard, false));
    assert!(matches!(e.state(), S::RequestingArm { attempt: 0, .. }));
    assert_eq!(command_of(e.poll(1_300 * MS)), ARM);
}

#[test]
fn unrelated_acks_are_ignored() {
    let mut e = requesting_offboard(true);
    let before = e.state();
    e.on_ack(
        1_100 * MS,
        &ack(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_ACCEPTED,
        ),
    );
    e.on_ack(
        1_100 * MS,
        &ack(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavResult::MAV_RESULT_DENIED,
        ),
    );
    assert_eq!(e.state(), before);
    let mut e = Engagement::new(cfg(true));
    e.on_ack(
        0,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    assert_eq!(e.state(), S::NotStreaming);
}

#[test]
fn arming_accepted_refused_timed_out_or_seen() {
    let e = engaged();
    assert_eq!(e.stats().refusals, 0);

    let mut e = requesting_arm();
    e.on_ack(
        1_020 * MS,
        &ack(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_DENIED,
        ),
    );
    assert_eq!(e.poll(1_200 * MS), None);
    assert_eq!(command_of(e.poll(1_320 * MS)), ARM);
    assert_eq!(e.stats().refusals, 1);

    let mut e = requesting_arm();
    assert_eq!(command_of(e.poll(1_510 * MS)), ARM);
    assert_eq!(e.stats().timeouts, 1);

    let mut e = requesting_arm();
    e.on_heartbeat(1_100 * MS, &hb(Px4Mode::Offboard, true));
    assert_eq!(e.state(), S::Engaged);
}

#[test]
fn leaving_offboard_before_arming_latches_an_override() {
    let mut e = requesting_arm();
    e.on_heartbeat(1_100 * MS, &hb(Px4Mode::AutoLoiter, false));
    assert_eq!(e.state(), S::Overridden);
    assert!(e.take_new_override().is_some());
    assert_eq!(e.poll(1_400 * MS), None);
    assert_eq!(e.poll(60_000 * MS), None);
}

#[test]
fn the_pilot_moving_the_mode_switch_during_the_request_latches_an_override() {
    let mut e = requesting_offboard(true);
    e.on_heartbeat(1_100 * MS, &hb(Px4Mode::Position, false));
    assert_eq!(e.state(), S::Overridden);
    let reason = e.take_new_override().expect("a new latch");
    assert!(reason.contains("POSCTL"), "{reason}");
    // Handed out once.
    assert_eq!(e.take_new_override(), None);
    assert_eq!(e.poll(10_000 * MS), None);
}

#[test]
fn without_the_bench_keys_no_command_ever_goes_out() {
    let mut e = Engagement::new(EngagementConfig {
        request_offboard: false,
        request_arm: false,
        ..cfg(false)
    });
    e.set_streaming(0, true);
    e.on_heartbeat(0, &hb(Px4Mode::AutoLoiter, false));
    for t in (0..60_000).step_by(10) {
        assert_eq!(e.poll(t * MS), None, "at {t} ms");
    }
    assert_eq!(e.state(), S::Streaming { since_ns: 0 });
    // The pilot arms and selects OFFBOARD: engaged; leaves: back to waiting.
    e.on_heartbeat(60_000 * MS, &hb(Px4Mode::Offboard, true));
    assert_eq!(e.state(), S::Engaged);
    e.on_heartbeat(61_000 * MS, &hb(Px4Mode::Position, true));
    assert!(matches!(e.state(), S::Streaming { .. }));
    assert_eq!(e.poll(70_000 * MS), None);
    // Nothing to latch, and a stored latch is ignored.
    assert_eq!(e.take_new_override(), None);
    e.restore_override("old".into());
    assert_eq!(e.override_reason(), None);
}

#[test]
fn acks_without_a_request_in_flight_are_counted_and_ignored() {
    // A stale ACK after a refusal, or one for a command never sent.
    let mut e = requesting_offboard(true);
    e.on_ack(
        1_100 * MS,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_DENIED),
    );
    e.on_ack(
        1_150 * MS,
        &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED),
    );
    assert!(matches!(e.state(), S::RequestingOffboard { .. }));
    assert_eq!(e.stats().unexpected_acks, 1);
    let mut e = Engagement::new(cfg(true));
    e.set_streaming(0, true);
    e.on_ack(
        10 * MS,
        &ack(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_ACCEPTED,
        ),
    );
    assert_eq!(e.state(), S::Streaming { since_ns: 0 });
    assert_eq!(e.stats().unexpected_acks, 1);
}

#[test]
fn a_restored_override_blocks_every_request_until_cleared() {
    let mut e = Engagement::new(cfg(true));
    e.restore_override("pilot switched to POSCTL".into());
    e.set_streaming(0, true);
    e.on_heartbeat(0, &hb(Px4Mode::AutoLoiter, false));
    assert_eq!(e.state(), S::Overridden);
    assert_eq!(e.poll(5_000 * MS), None);
    // Already persisted: not handed out again.
    assert_eq!(e.take_new_override(), None);
    e.clear_override(5_000 * MS);
    assert_eq!(
        e.state(),
        S::Streaming {
            since_ns: 5_000 * MS
        }
    );
    assert_eq!(command_of(e.poll(6_000 * MS)), SET_OFFBOARD);
}

#[test]
fn an_override_latches_until_an_operator_clears_it() {
    let mut e = engaged();
    e.on_heartbeat(2_000 * MS, &hb(Px4Mode::Offboard, true));
    assert_eq!(e.state(), S::Engaged);
    e.on_heartbeat(3_000 * MS, &hb(Px4Mode::Position, true));
    assert_eq!(e.state(), S::Overridden);
    assert_eq!(e.stats().overrides, 1);
    assert!(e.take_new_override().is_some());
    // Overridden: no attempt to take control back, also across stream gaps.
    assert_eq!(e.poll(10_000 * MS), None);
    e.set_streaming(10_000 * MS, false);
    e.set_streaming(12_000 * MS, true);
    assert_eq!(e.state(), S::Overridden);
    assert_eq!(e.poll(20_000 * MS), None);
    // The pilot may hand control back by hand: engaged, still latched.
    e.on_heartbeat(21_000 * MS, &hb(Px4Mode::Offboard, true));
    assert_eq!(e.state(), S::Engaged);
    assert!(e.override_reason().is_some());
    // Disarmed (landed): overridden again, no arm request.
    e.on_heartbeat(22_000 * MS, &hb(Px4Mode::Offboard, false));
    assert_eq!(e.state(), S::Overridden);
    assert_eq!(e.poll(30_000 * MS), None);
    // The operator clears it: a new engagement cycle.
    e.clear_override(30_000 * MS);
    assert_eq!(e.override_reason(), None);
    assert_eq!(command_of(e.poll(31_000 * MS)), ARM);
}

#[test]
fn stopping_the_stream_from_any_state_gives_not_streaming() {
    let mut states = vec![requesting_offboard(true), requesting_arm(), engaged()];
    let mut o = engaged();
    o.on_heartbeat(2_000 * MS, &hb(Px4Mode::AutoLoiter, true));
    states.push(o);
    let mut s = Engagement::new(cfg(true));
    s.set_streaming(0, true);
    states.push(s);
    for (i, mut e) in states.into_iter().enumerate() {
        e.set_streaming(5_000 * MS, false);
        assert_eq!(e.state(), S::NotStreaming);
        assert_eq!(e.poll(9_000 * MS), None);
        e.set_streaming(9_000 * MS, true);
        match i {
            // Engaged and still armed in OFFBOARD: engaged again.
            2 => assert_eq!(e.state(), S::Engaged),
            // The override stays latched.
            3 => assert_eq!(e.state(), S::Overridden),
            // Otherwise a new cycle starts from Streaming.
            _ => assert_eq!(
                e.state(),
                S::Streaming {
                    since_ns: 9_000 * MS
                }
            ),
        }
    }
}

#[test]
fn state_codes_and_names_are_distinct() {
    let all = [
        S::NotStreaming,
        S::Streaming { since_ns: 0 },
        S::RequestingOffboard {
            attempt: 0,
            retry_at_ns: 0,
        },
        S::RequestingArm {
            attempt: 0,
            retry_at_ns: 0,
        },
        S::Engaged,
        S::Overridden,
    ];
    let codes: Vec<u8> = all.iter().map(|s| s.code()).collect();
    assert_eq!(codes, [0, 1, 2, 3, 4, 5]);
    let mut names: Vec<&str> = all.iter().map(|s| s.name()).collect();
    names.dedup();
    assert_eq!(names.len(), 6);
}

#[test]
fn no_request_until_the_planner_is_ready() {
    let mut e = Engagement::new(cfg(true));
    e.set_streaming(0, true);
    e.on_heartbeat(0, &hb(Px4Mode::AutoLoiter, false));
    e.set_planner_ready(false);
    assert_eq!(e.poll(2_000 * MS), None);
    assert_eq!(e.state(), S::Streaming { since_ns: 0 });
    e.set_planner_ready(true);
    assert_eq!(command_of(e.poll(2_001 * MS)), SET_OFFBOARD);
}
