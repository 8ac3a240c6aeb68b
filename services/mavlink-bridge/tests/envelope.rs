//! The fixed envelope holds on the wire: a bridge configured from an
//! airframe built in code (never validated) with 30 m/s bounds flies the
//! emulated autopilot over loopback UDP, and what the autopilot receives
//! stays within `uam_msgs::envelope`.

use std::sync::Arc;
use std::time::Duration;

use uam_config::Airframe;
use uam_mavlink_bridge::{Action, Bridge, BridgeConfig, EngagementState, Reference};
use uam_mavlink_link::mavlink::dialects::common::MavMessage;
use uam_mavlink_link::messages::{COMPONENT_ONBOARD_COMPUTER, parse_velocity_setpoint};
use uam_mavlink_link::{LinkConfig, MavLink, Px4Mode, VelocitySetpoint};
use uam_msgs::envelope;
use uam_px4_emu::{Clock, EmulatedAutopilot, EmulatorConfig, WallClock};

const MS: u64 = 1_000_000;

/// The paper airframe widened in code past anything validation accepts.
fn over_wide_airframe() -> Airframe {
    let mut a = Airframe::paper();
    a.body.velocity_mps = [[-30.0, 30.0]; 3];
    a.body.yaw_rate_radps = [-30.0, 30.0];
    // Bench keys: the bridge engages the emulated vehicle itself.
    a.mavlink.request_offboard = true;
    a.mavlink.request_arm = true;
    a
}

#[test]
fn an_airframe_wider_than_the_envelope_still_sends_at_most_the_envelope_to_the_autopilot() {
    let config = BridgeConfig::from_airframe(&over_wide_airframe());
    assert_eq!(config.limits.velocity_enu_mps, [[-30.0, 30.0]; 3]);
    let clock = Arc::new(WallClock::new());
    let link = MavLink::open(&LinkConfig::new(
        "udpin:127.0.0.1:0",
        1,
        COMPONENT_ONBOARD_COMPUTER,
    ))
    .expect("bridge link");
    let port = link.local_addr().expect("bound").port();
    let autopilot = EmulatedAutopilot::spawn(
        &LinkConfig::new(format!("udpout:127.0.0.1:{port}"), 1, 1),
        EmulatorConfig::no_ev_needed(),
        clock.clone(),
    )
    .expect("emulated autopilot");
    let ap = autopilot.handle();
    let mut bridge = Bridge::new(config).expect("bridge");

    // Streams `reference` every 20 ms for `dur_ms`; returns what the bridge
    // put on the wire and what the autopilot decoded from it.
    let run = |bridge: &mut Bridge, dur_ms: u64, reference: VelocitySetpoint| {
        let (mut sent, mut received) = (Vec::new(), Vec::new());
        let end = clock.now_ns() + dur_ms * MS;
        let mut next_ref = clock.now_ns();
        while clock.now_ns() < end {
            let now = clock.now_ns();
            if now >= next_ref {
                let r = Reference {
                    stamp_ns: now,
                    setpoint: reference,
                };
                bridge.on_reference(now, r);
                next_ref = now + 20 * MS;
            }
            for a in bridge.poll(now) {
                link.send(a.message()).expect("send");
                if let Action::SendSetpoint {
                    msg: MavMessage::SET_POSITION_TARGET_LOCAL_NED(d),
                    ..
                } = &a
                {
                    sent.push(parse_velocity_setpoint(d).expect("a velocity setpoint"));
                }
            }
            let wait = bridge
                .next_deadline_ns()
                .saturating_sub(clock.now_ns())
                .clamp(100_000, MS);
            if let Ok(Some((h, m))) = link.recv_timeout(Duration::from_nanos(wait)) {
                bridge.on_message(clock.now_ns(), &h, &m);
            }
            if let Some((_, sp)) = ap.status().wire_setpoint {
                received.push(sp);
            }
        }
        (sent, received)
    };

    run(&mut bridge, 5_000, VelocitySetpoint::ZERO);
    assert_eq!(bridge.state(), EngagementState::Engaged);
    let cmd = ap.command();
    assert!(cmd.armed && cmd.mode == Px4Mode::Offboard, "{cmd:?}");

    for sign in [1.0, -1.0] {
        let wild = VelocitySetpoint {
            velocity_enu_mps: [30.0 * sign, -30.0 * sign, 30.0 * sign],
            yaw_rate_radps: 30.0 * sign,
        };
        let (sent, received) = run(&mut bridge, 400, wild);
        assert!(sent.len() >= 10, "{} setpoints sent", sent.len());
        assert!(
            received.len() >= 10,
            "{} setpoints received",
            received.len()
        );
        let h = envelope::BODY_HORIZONTAL_VELOCITY_MPS.max;
        let v = envelope::BODY_VERTICAL_VELOCITY_MPS.max;
        let y = envelope::BODY_YAW_RATE_RADPS.max;
        let at_envelope = [h * sign, -h * sign, v * sign];
        for sp in sent.iter().chain(&received) {
            for (i, lim) in [h, h, v].iter().enumerate() {
                assert!(
                    sp.velocity_enu_mps[i].abs() <= lim + 1e-6,
                    "axis {i}: {sp:?} beyond the envelope"
                );
            }
            assert!(sp.yaw_rate_radps.abs() <= y + 1e-6, "{sp:?}");
        }
        // The reference was clamped to the envelope, not dropped: the last
        // setpoint the autopilot got is the envelope's corner.
        let last = received.last().expect("received");
        for (got, want) in last.velocity_enu_mps.iter().zip(at_envelope) {
            assert!((got - want).abs() < 1e-5, "{last:?}");
        }
        assert!((last.yaw_rate_radps - y * sign).abs() < 1e-5, "{last:?}");
    }
    let stats = bridge.status(clock.now_ns()).stats;
    assert!(stats.clamped >= 20, "{stats:?}");
    autopilot.stop();
}
