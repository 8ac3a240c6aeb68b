//! The threaded emulated autopilot over loopback UDP, on a clock the test owns.

use std::sync::Arc;
use std::time::{Duration, Instant};

use uam_mavlink_link::mavlink::dialects::common::MavResult;
use uam_mavlink_link::messages::{arm_disarm, set_mode, velocity_setpoint};
use uam_mavlink_link::telemetry::{Telemetry, parse_telemetry};
use uam_mavlink_link::{LinkConfig, MavLink, Px4Mode, Target, VelocitySetpoint};
use uam_px4_emu::{Clock, EmulatedAutopilot, EmulatorConfig, ManualClock, PlantState};

const MS: u64 = 1_000_000;

fn wait_for(mut ok: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + Duration::from_secs(3);
    while Instant::now() < deadline {
        if ok() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    false
}

fn ack_of(link: &MavLink) -> Option<MavResult> {
    let deadline = Instant::now() + Duration::from_secs(2);
    while Instant::now() < deadline {
        if let Ok(Some((_, m))) = link.recv_timeout(Duration::from_millis(20))
            && let Some(Telemetry::CommandAck(a)) = parse_telemetry(&m)
        {
            return Some(a.result);
        }
    }
    None
}

#[test]
fn serves_commands_setpoints_and_telemetry_on_the_owners_clock() {
    let clock = Arc::new(ManualClock::new(0));
    let ap = EmulatedAutopilot::spawn(
        &LinkConfig::new("udpin:127.0.0.1:0", 1, 1),
        EmulatorConfig::no_ev_needed(),
        clock.clone(),
    )
    .unwrap();
    let handle = ap.handle();
    handle.set_plant(PlantState {
        position_enu_m: [0.0, 0.0, 2.0],
        ..PlantState::default()
    });
    let port = ap.local_addr().unwrap().port();
    let gcs = MavLink::open(&LinkConfig::new(format!("udpout:127.0.0.1:{port}"), 1, 191)).unwrap();
    let sp = VelocitySetpoint {
        velocity_enu_mps: [0.0, 0.0, 0.5],
        yaw_rate_radps: 0.0,
    };
    for i in 0..10 {
        clock.set_ns(i * 100 * MS);
        gcs.send(&velocity_setpoint(0, Target::default(), &sp))
            .unwrap();
        assert!(wait_for(|| handle.status().stats.setpoints == i + 1));
    }
    gcs.send(&set_mode(Target::default(), Px4Mode::Offboard))
        .unwrap();
    assert_eq!(ack_of(&gcs), Some(MavResult::MAV_RESULT_ACCEPTED));
    gcs.send(&arm_disarm(Target::default(), true)).unwrap();
    assert_eq!(ack_of(&gcs), Some(MavResult::MAV_RESULT_ACCEPTED));
    let cmd = handle.command();
    assert!(cmd.armed && cmd.mode == Px4Mode::Offboard);
    assert!((cmd.setpoint.velocity_enu_mps[2] - 0.5).abs() < 1e-6);

    // Telemetry flows and reports the plant in ENU (2 m up).
    let mut up = None;
    let deadline = Instant::now() + Duration::from_secs(2);
    while up.is_none() && Instant::now() < deadline {
        clock.advance_ns(MS);
        if let Ok(Some((_, m))) = gcs.recv_timeout(Duration::from_millis(5))
            && let Some(Telemetry::LocalPosition(p)) = parse_telemetry(&m)
        {
            up = Some(p.position_enu_m[2]);
        }
    }
    assert!((up.expect("LOCAL_POSITION_NED") - 2.0).abs() < 1e-6);

    // Real time passes but the clock stands still: no offboard loss.
    let frozen = clock.now_ns();
    std::thread::sleep(Duration::from_millis(1_200));
    assert_eq!(handle.command().mode, Px4Mode::Offboard);
    // The owner's clock passes COM_OF_LOSS_T: hold, zero velocity.
    clock.set_ns(frozen.max(900 * MS) + 1_100 * MS);
    assert!(wait_for(|| handle.command().mode == Px4Mode::AutoLoiter));
    assert_eq!(handle.command().setpoint, VelocitySetpoint::ZERO);
    assert!(handle.status().link.rx_messages >= 12);
    ap.stop();
}

#[test]
fn a_cut_link_neither_takes_in_nor_sends_while_the_autopilot_runs_on() {
    let clock = Arc::new(ManualClock::new(0));
    let ap = EmulatedAutopilot::spawn(
        &LinkConfig::new("udpin:127.0.0.1:0", 1, 1),
        EmulatorConfig::no_ev_needed(),
        clock.clone(),
    )
    .unwrap();
    let handle = ap.handle();
    let port = ap.local_addr().unwrap().port();
    let gcs = MavLink::open(&LinkConfig::new(format!("udpout:127.0.0.1:{port}"), 1, 191)).unwrap();
    let sp = VelocitySetpoint::ZERO;
    gcs.send(&velocity_setpoint(0, Target::default(), &sp))
        .unwrap();
    assert!(wait_for(|| handle.status().stats.setpoints == 1));
    // The peer is known: telemetry flows.
    let heard = |gcs: &MavLink| {
        let deadline = Instant::now() + Duration::from_millis(300);
        while Instant::now() < deadline {
            clock.advance_ns(MS);
            if let Ok(Some(_)) = gcs.recv_timeout(Duration::from_millis(5)) {
                return true;
            }
        }
        false
    };
    assert!(heard(&gcs));
    handle.set_link_cut(true);
    assert!(wait_for(|| handle.status().link_cut));
    while gcs
        .recv_timeout(Duration::from_millis(20))
        .ok()
        .flatten()
        .is_some()
    {}
    gcs.send(&velocity_setpoint(0, Target::default(), &sp))
        .unwrap();
    assert!(!heard(&gcs), "nothing is sent while cut");
    assert_eq!(handle.status().stats.setpoints, 1, "nothing is taken in");
    assert!(handle.status().dropped_while_cut > 1);
    // Restored: both ways again.
    handle.set_link_cut(false);
    assert!(wait_for(|| !handle.status().link_cut));
    gcs.send(&velocity_setpoint(0, Target::default(), &sp))
        .unwrap();
    assert!(wait_for(|| handle.status().stats.setpoints == 2));
    assert!(heard(&gcs));
    handle.failsafe();
    assert!(wait_for(|| handle.status().stats.failsafes == 1));
    assert_eq!(handle.command().mode, Px4Mode::AutoLoiter);
    ap.stop();
}

#[test]
fn a_ground_station_link_sees_the_telemetry_and_is_answered_on_its_own() {
    use uam_mavlink_link::mavlink::dialects::common::{MavCmd, MavMessage};
    use uam_mavlink_link::messages::command_long;
    let clock = Arc::new(ManualClock::new(0));
    // QGroundControl listens (here on an ephemeral port); the autopilot pushes to it.
    let qgc = MavLink::open(&LinkConfig::new("udpin:127.0.0.1:0", 255, 190)).unwrap();
    let qgc_port = qgc.local_addr().unwrap().port();
    let ap = EmulatedAutopilot::spawn_with_gcs(
        &LinkConfig::new("udpin:127.0.0.1:0", 1, 1),
        Some(&LinkConfig::new(
            format!("udpout:127.0.0.1:{qgc_port}"),
            1,
            1,
        )),
        EmulatorConfig::no_ev_needed(),
        clock.clone(),
    )
    .unwrap();
    let handle = ap.handle();
    let port = ap.local_addr().unwrap().port();
    let companion =
        MavLink::open(&LinkConfig::new(format!("udpout:127.0.0.1:{port}"), 1, 191)).unwrap();
    let heartbeat_on = |l: &MavLink| {
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline {
            clock.advance_ns(20 * MS);
            if let Ok(Some((_, MavMessage::HEARTBEAT(_)))) =
                l.recv_timeout(Duration::from_millis(5))
            {
                return true;
            }
        }
        false
    };
    assert!(heartbeat_on(&qgc), "the ground station hears the autopilot");
    // The companion's link is cut: the ground station still hears it.
    companion
        .send(&velocity_setpoint(
            0,
            Target::default(),
            &VelocitySetpoint::ZERO,
        ))
        .unwrap();
    assert!(wait_for(|| handle.status().stats.setpoints == 1));
    handle.set_link_cut(true);
    assert!(wait_for(|| handle.status().link_cut));
    while qgc
        .recv_timeout(Duration::from_millis(10))
        .ok()
        .flatten()
        .is_some()
    {}
    assert!(heartbeat_on(&qgc));
    // A command from the ground station is answered to it.
    qgc.send(&command_long(
        Target::default(),
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ))
    .unwrap();
    let (mut version, mut acked) = (false, false);
    let deadline = Instant::now() + Duration::from_secs(2);
    while !(version && acked) && Instant::now() < deadline {
        match qgc.recv_timeout(Duration::from_millis(20)) {
            Ok(Some((_, MavMessage::AUTOPILOT_VERSION(_)))) => version = true,
            Ok(Some((_, MavMessage::COMMAND_ACK(a)))) => {
                assert_eq!((a.target_system, a.target_component), (255, 190));
                acked = true;
            }
            _ => {}
        }
    }
    assert!(version && acked);
    // The status is a snapshot the server's loop refreshes: wait for it.
    assert!(wait_for(|| handle
        .status()
        .gcs_link
        .is_some_and(|g| g.rx_messages >= 1)));
    ap.stop();
}

/// A SETUP_SIGNING addressed to the autopilot.
fn setup_signing(key: [u8; 32]) -> uam_mavlink_link::MavMessage {
    uam_mavlink_link::MavMessage::SETUP_SIGNING(
        uam_mavlink_link::mavlink::dialects::common::SETUP_SIGNING_DATA {
            initial_timestamp: if key == [0; 32] { 0 } else { 1 },
            target_system: 1,
            target_component: 1,
            secret_key: key,
        },
    )
}

#[test]
fn with_a_key_it_drops_unsigned_setpoints_and_signs_what_it_sends() {
    use uam_mavlink_link::SigningSettings;
    let key = [0x3C; 32];
    let ap = EmulatedAutopilot::spawn(
        &{
            let mut c = LinkConfig::new("udpin:127.0.0.1:0", 1, 1);
            c.signing = Some(uam_px4_emu::px4_signing(key));
            c
        },
        EmulatorConfig::no_ev_needed(),
        Arc::new(uam_px4_emu::WallClock::new()),
    )
    .unwrap();
    let handle = ap.handle();
    let port = ap.local_addr().unwrap().port();
    let client = |signing: Option<SigningSettings>| {
        let mut c = LinkConfig::new(format!("udpout:127.0.0.1:{port}"), 1, 191);
        c.signing = signing;
        MavLink::open(&c).unwrap()
    };
    let sp = VelocitySetpoint {
        velocity_enu_mps: [0.5, 0.0, 0.0],
        yaw_rate_radps: 0.0,
    };
    let setpoint = velocity_setpoint(0, Target::default(), &sp);
    // Unsigned, and signed with another key: dropped at the link, counted.
    let unsigned = client(None);
    let forged = client(Some(SigningSettings::with_key([0x3D; 32], 0)));
    for _ in 0..5 {
        unsigned.send(&setpoint).unwrap();
        forged.send(&setpoint).unwrap();
    }
    assert!(wait_for(|| handle.status().link.rx_bad_signature == 10));
    assert_eq!(handle.status().stats.setpoints, 0);
    assert!(handle.status().wire_setpoint.is_none());
    // An unsigned SETUP_SIGNING cannot change the key either.
    unsigned.send(&setup_signing([0x3D; 32])).unwrap();
    unsigned.send(&setup_signing([0; 32])).unwrap();
    assert!(wait_for(|| handle.status().link.rx_bad_signature == 12));
    assert_eq!(handle.status().stats.signing_setups, 0);
    // A HEARTBEAT passes unsigned, as PX4's allowlist says.
    let rx = handle.status().link.rx_messages;
    unsigned
        .send(&uam_mavlink_link::messages::onboard_heartbeat())
        .unwrap();
    assert!(wait_for(|| handle.status().link.rx_messages == rx + 1));
    // Signed with its key: accepted; and its replies are signed (the
    // signed client accepts only signed frames).
    let good = client(Some(SigningSettings::with_key(key, 1)));
    good.send(&setpoint).unwrap();
    assert!(wait_for(|| handle.status().stats.setpoints == 1));
    good.send(&uam_mavlink_link::messages::onboard_heartbeat())
        .unwrap();
    let got = (0..50).any(|_| matches!(good.recv_timeout(Duration::from_millis(20)), Ok(Some(_))));
    assert!(got, "nothing signed came back: {:?}", good.stats());
    assert_eq!(good.stats().rx_bad_signature, 0);
    // A signed SETUP_SIGNING with a blank key turns signing off, as PX4 does:
    // unsigned setpoints pass from then on.
    good.send(&setup_signing([0; 32])).unwrap();
    assert!(wait_for(|| handle.status().stats.signing_setups == 1));
    unsigned.send(&setpoint).unwrap();
    assert!(wait_for(|| handle.status().stats.setpoints == 2));
    // With no key, the first SETUP_SIGNING (unsigned) sets one.
    unsigned.send(&setup_signing([0x3E; 32])).unwrap();
    assert!(wait_for(|| handle.status().stats.signing_setups == 2));
    unsigned.send(&setpoint).unwrap();
    let newkey = client(Some(SigningSettings::with_key([0x3E; 32], 1)));
    newkey.send(&setpoint).unwrap();
    assert!(wait_for(|| handle.status().stats.setpoints == 3));
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(
        handle.status().stats.setpoints,
        3,
        "the unsigned one was dropped"
    );
}

#[test]
fn a_key_provisioned_with_setup_signing_is_used_and_only_the_key_holder_changes_it() {
    use uam_mavlink_link::provision::setup_signing;
    let ap = EmulatedAutopilot::spawn(
        &LinkConfig::new("udpin:127.0.0.1:0", 1, 1),
        EmulatorConfig::no_ev_needed(),
        Arc::new(uam_px4_emu::WallClock::new()),
    )
    .unwrap();
    let handle = ap.handle();
    let url = format!("udpout:127.0.0.1:{}", ap.local_addr().unwrap().port());
    let target = Target::default();
    let wait = Duration::from_secs(4);
    let (k1, k2) = ([0x61; 32], [0x62; 32]);
    // No key yet: the first SETUP_SIGNING (unsigned) sets one, and the
    // autopilot's heartbeats come signed with it.
    setup_signing(&url, target, k1, None, wait).unwrap();
    assert_eq!(handle.status().stats.signing_setups, 1);
    // From then on an unsigned setpoint is dropped.
    let unsigned = MavLink::open(&LinkConfig::new(url.clone(), 1, 191)).unwrap();
    let sp = velocity_setpoint(0, Target::default(), &VelocitySetpoint::ZERO);
    unsigned.send(&sp).unwrap();
    assert!(wait_for(|| handle.status().link.rx_bad_signature >= 1));
    assert_eq!(handle.status().stats.setpoints, 0);
    // Changing the key needs the current one: without it the autopilot does
    // not even answer (only an authenticated frame sets where it replies).
    let e = setup_signing(&url, target, k2, None, Duration::from_secs(2)).unwrap_err();
    assert!(e.to_string().contains("give it as the current key"), "{e}");
    assert_eq!(handle.status().stats.signing_setups, 1);
    setup_signing(&url, target, k2, Some(k1), wait).unwrap();
    assert_eq!(handle.status().stats.signing_setups, 2);
}
