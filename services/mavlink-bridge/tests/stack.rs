//! Settings from an airframe, and the conversions between the core and the
//! stack's messages (references, `autopilot/state`, `trace/hops`, health).

use uam_config::Airframe;
use uam_mavlink_bridge::stack::{self, HopTracer, StateChange};
use uam_mavlink_bridge::{
    Action, AutopilotView, Bridge, BridgeConfig, BridgeError, Checked, EngagementState,
    SetpointSource, Stamped, link_config,
};
use uam_mavlink_link::mavlink::dialects::common::{MavAutopilot, MavState, MavType};
use uam_mavlink_link::messages::message_id;
use uam_mavlink_link::telemetry::{Attitude, Heartbeat, LocalPosition, Odometry};
use uam_mavlink_link::{LinkStats, MavHeader, Px4Mode, Target};
use uam_msgs::{BodyVelocityRef, FlightMode, LandedState, NodeId, ServiceState, Trace};

const MS: u64 = 1_000_000;

#[test]
fn bridge_config_of_the_paper_airframe() {
    let a = Airframe::paper();
    let c = BridgeConfig::from_airframe(&a);
    c.validate().unwrap();
    assert_eq!(
        c.target,
        Target {
            system: 1,
            component: 1
        }
    );
    // The shipped airframe: the pilot arms and selects OFFBOARD.
    assert!(!c.request_offboard && !c.request_arm);
    assert_eq!((c.own.system, c.own.component), (1, 191));
    assert_eq!(c.setpoint_period_ns, 20 * MS);
    assert_eq!(c.stale_after_ns, 100 * MS);
    assert_eq!(c.stop_streaming_after_ns, 1_000 * MS);
    assert_eq!(c.autopilot_timeout_ns, 3_000 * MS);
    assert_eq!(
        c.streams,
        vec![
            (message_id::LOCAL_POSITION_NED, 50.0),
            (message_id::ATTITUDE, 50.0),
            (message_id::CURRENT_MODE, 50.0),
            (message_id::EXTENDED_SYS_STATE, 5.0)
        ]
    );
    assert_eq!(c.limits.velocity_enu_mps, a.body.velocity_mps);
    assert_eq!(c.limits.yaw_rate_radps, a.body.yaw_rate_radps);
    assert_eq!(c.limits.velocity_enu_mps[2], [-0.2, 0.2]);
}

#[test]
fn bridge_config_follows_overrides() {
    let set = [
        "mavlink.target_system=7",
        "mavlink.target_component=3",
        "mavlink.request_offboard=true",
        "mavlink.request_arm=true",
        "mavlink.setpoint_rate_hz=100.0",
        "mavlink.telemetry_rate_hz=20.0",
        "timeouts.reference_ms=50.0",
        "timeouts.no_reference_ms=400.0",
        "timeouts.heartbeat_ms=1500.0",
        "body.velocity_mps=[[-0.1, 0.3], [-0.4, 0.2], [-0.05, 0.15]]",
        "body.yaw_rate_radps=[-0.25, 0.35]",
    ]
    .map(String::from);
    let a = Airframe::paper_with(&set).unwrap();
    let c = BridgeConfig::from_airframe(&a);
    c.validate().unwrap();
    assert_eq!(
        c.target,
        Target {
            system: 7,
            component: 3
        }
    );
    assert!(c.request_offboard && c.request_arm);
    assert_eq!(c.setpoint_period_ns, 10 * MS);
    assert_eq!(c.stale_after_ns, 50 * MS);
    assert_eq!(c.stop_streaming_after_ns, 400 * MS);
    assert_eq!(c.autopilot_timeout_ns, 1_500 * MS);
    // The telemetry rate; the landed state keeps PX4's onboard 5 Hz.
    assert!(
        c.streams
            .iter()
            .all(|&(id, hz)| hz == 20.0 || (id, hz) == (message_id::EXTENDED_SYS_STATE, 5.0))
    );
    assert_eq!(
        c.limits.velocity_enu_mps,
        [[-0.1, 0.3], [-0.4, 0.2], [-0.05, 0.15]]
    );
    assert_eq!(c.limits.yaw_rate_radps, [-0.25, 0.35]);
    // A bridge built from it clamps to these bounds.
    let mut b = Bridge::new(c).unwrap();
    let r = stack::reference_of(&body_ref(0, 5, [1.0, -1.0, 1.0], -1.0));
    let Checked::Clamped(r) = b.on_reference(0, r) else {
        panic!("not clamped")
    };
    assert_eq!(r.setpoint.velocity_enu_mps, [0.3, -0.4, 0.15]);
    assert_eq!(r.setpoint.yaw_rate_radps, -0.25);
}

fn temp_file(name: &str, contents: &[u8]) -> std::path::PathBuf {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let p = std::env::temp_dir().join(format!("uam-bridge-{}-{name}", std::process::id()));
    let _ = std::fs::remove_file(&p);
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&p)
        .unwrap();
    f.write_all(contents).unwrap();
    p
}

#[test]
fn link_config_signs_and_learns_only_the_autopilot() {
    // The shipped airframe signs with /etc/uam/mavlink.key: absent here,
    // the bridge refuses to start, naming the key and the path.
    let a = Airframe::paper_with(&["mavlink.url=\"udpout:127.0.0.1:14999\"".into()]).unwrap();
    let err = link_config(&a).unwrap_err().to_string();
    assert!(
        err.contains("mavlink.signing_key_file") && err.contains("/etc/uam/mavlink.key"),
        "{err}"
    );

    let key = temp_file("good.key", format!("{}\n", "ab".repeat(32)).as_bytes());
    let set = [
        "mavlink.url=\"udpin:127.0.0.1:0\"".to_string(),
        format!("mavlink.signing_key_file=\"{}\"", key.display()),
        "mavlink.signing_link_id=9".into(),
    ];
    let l = link_config(&Airframe::paper_with(&set).unwrap()).unwrap();
    assert_eq!((l.system_id, l.component_id), (1, 191));
    assert_eq!(
        l.peer_ids,
        Some((1, 1)),
        "replies go only to the configured autopilot"
    );
    let s = l.signing.unwrap();
    assert_eq!(s.key, [0xab; 32]);
    assert_eq!(s.link_id, 9);
    assert!(s.sign_outgoing && !s.allow_unsigned && s.accept_unsigned_ids.is_empty());

    // A key file its group or others may read is refused, by key and path.
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o640)).unwrap();
    }
    let err = link_config(&Airframe::paper_with(&set).unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("mavlink.signing_key_file")
            && err.contains(&key.display().to_string())
            && err.contains("0640"),
        "{err}"
    );

    let bad = temp_file("bad.key", b"not a key");
    let set = [format!("mavlink.signing_key_file=\"{}\"", bad.display())];
    let err = link_config(&Airframe::paper_with(&set).unwrap()).unwrap_err();
    assert!(matches!(err, BridgeError::Signing(_)), "{err}");

    // A serial link may be unsigned, explicitly.
    let text = uam_config::PAPER_AIRFRAME_TOML.replace(
        "signing_key_file = \"/etc/uam/mavlink.key\"",
        "allow_unsigned_serial = true",
    );
    let a = Airframe::from_toml(
        &text,
        "serial.toml",
        &["mavlink.url=serial:/dev/ttyS1:921600".into()],
    )
    .unwrap();
    assert!(link_config(&a).unwrap().signing.is_none());
    let _ = std::fs::remove_file(key);
    let _ = std::fs::remove_file(bad);
}

#[test]
fn flight_modes() {
    use FlightMode as F;
    for (px4, want) in [
        (Px4Mode::Manual, F::Manual),
        (Px4Mode::Stabilized, F::Manual),
        (Px4Mode::Acro, F::Manual),
        (Px4Mode::Altitude, F::Manual),
        (Px4Mode::Position, F::Position),
        (Px4Mode::AutoLoiter, F::Hold),
        (Px4Mode::Offboard, F::Offboard),
        (Px4Mode::AutoLand, F::Land),
        (Px4Mode::AutoRtl, F::Unknown),
        (Px4Mode::AutoMission, F::Unknown),
        (Px4Mode::AutoTakeoff, F::Unknown),
        (Px4Mode::AutoReady, F::Unknown),
        (Px4Mode::Other { main: 9, sub: 1 }, F::Unknown),
    ] {
        assert_eq!(stack::flight_mode(px4), want, "{px4}");
    }
}

fn heartbeat(mode: Px4Mode, armed: bool) -> Heartbeat {
    Heartbeat {
        mav_type: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        armed,
        custom_mode_enabled: true,
        mode,
        custom_mode: mode.to_custom_mode(),
        system_status: MavState::MAV_STATE_ACTIVE,
    }
}

fn view() -> AutopilotView {
    AutopilotView {
        heartbeat: Some(Stamped {
            rx_ns: 900 * MS,
            value: heartbeat(Px4Mode::Offboard, true),
        }),
        lost: false,
        local_position: Some(Stamped {
            rx_ns: 1_000 * MS,
            value: LocalPosition {
                time_boot_ms: 1,
                position_enu_m: [1.0, -2.0, 3.0],
                velocity_enu_mps: [0.1, -0.2, 0.3],
            },
        }),
        attitude: Some(Stamped {
            rx_ns: 1_010 * MS,
            value: Attitude {
                time_boot_ms: 1,
                rpy_rad: [0.01, -0.02, 1.5],
                quat_wxyz: [1.0, 0.0, 0.0, 0.0],
                body_rates_flu_radps: [0.4, -0.5, 0.6],
            },
        }),
        odometry: None,
        heartbeat_rx_ns: Some(900 * MS),
        landed: None,
    }
}

#[test]
fn autopilot_state_in_enu_with_validity() {
    assert_eq!(
        stack::autopilot_state(&AutopilotView::default(), 0, 200 * MS),
        None
    );
    let v = view();
    let s = stack::autopilot_state(&v, 1_100 * MS, 200 * MS).unwrap();
    assert_eq!(s.header.stamp_ns, 1_010 * MS);
    assert_eq!(s.position_w_m, [1.0, -2.0, 3.0]);
    assert_eq!(s.velocity_w_mps, [0.1, -0.2, 0.3]);
    assert_eq!(s.rpy_rad, [0.01, -0.02, 1.5]);
    assert_eq!(s.angular_velocity_b_radps, [0.4, -0.5, 0.6]);
    assert_eq!(
        (s.armed, s.mode, s.custom_mode),
        (1, FlightMode::Offboard as u64, 0x0006_0000)
    );
    assert_eq!(
        (s.heartbeat_ok, s.position_valid, s.attitude_valid),
        (1, 1, 1)
    );
    // Old samples are no longer valid; a lost heartbeat is flagged.
    let s = stack::autopilot_state(&v, 1_205 * MS, 200 * MS).unwrap();
    assert_eq!((s.position_valid, s.attitude_valid), (0, 1));
    let lost = AutopilotView { lost: true, ..v };
    let s = stack::autopilot_state(&lost, 1_100 * MS, 200 * MS).unwrap();
    assert_eq!(s.heartbeat_ok, 0);
    // A heartbeat alone: stamped at its reception, nothing valid.
    let hb_only = AutopilotView {
        local_position: None,
        attitude: None,
        ..v
    };
    let s = stack::autopilot_state(&hb_only, 1_000 * MS, 200 * MS).unwrap();
    assert_eq!(s.header.stamp_ns, 900 * MS);
    assert_eq!((s.position_valid, s.attitude_valid), (0, 0));
}

#[test]
fn newer_odometry_replaces_position_and_attitude() {
    let yaw: f64 = 0.7;
    let mut v = view();
    v.odometry = Some(Stamped {
        rx_ns: 1_050 * MS,
        value: Odometry {
            time_usec: 1,
            position_enu_m: [5.0, 6.0, 7.0],
            quat_wxyz: [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()],
            velocity_enu_mps: [-1.0, 0.0, 1.0],
            body_rates_flu_radps: [0.0, 0.0, 0.2],
        },
    });
    let s = stack::autopilot_state(&v, 1_060 * MS, 200 * MS).unwrap();
    assert_eq!(s.header.stamp_ns, 1_050 * MS);
    assert_eq!(s.position_w_m, [5.0, 6.0, 7.0]);
    assert_eq!(s.velocity_w_mps, [-1.0, 0.0, 1.0]);
    assert!((s.rpy_rad[2] - yaw).abs() < 1e-12);
    assert!(s.rpy_rad[0].abs() < 1e-12 && s.rpy_rad[1].abs() < 1e-12);
    assert_eq!(s.angular_velocity_b_radps, [0.0, 0.0, 0.2]);
}

#[test]
fn state_change_only_on_new_telemetry() {
    let mut c = StateChange::default();
    assert!(!c.changed(&AutopilotView::default()));
    let mut v = view();
    assert!(c.changed(&v));
    assert!(!c.changed(&v));
    v.attitude.as_mut().unwrap().rx_ns += MS;
    assert!(c.changed(&v));
    assert!(!c.changed(&v));
    v.lost = true;
    assert!(c.changed(&v));
    assert!(!c.changed(&v));
}

fn body_ref(seq: u64, stamp_ms: u64, v: [f64; 3], yaw_rate: f64) -> BodyVelocityRef {
    let mut m = BodyVelocityRef {
        velocity_w_mps: v,
        yaw_rate_radps: yaw_rate,
        ..Default::default()
    };
    m.header.seq = seq;
    m.header.stamp_ns = stamp_ms * MS;
    m.header.trace = Trace::start(77, NodeId::Simulator, 10, 20);
    m.header.trace.push(uam_msgs::Hop {
        node_id: NodeId::Planner as u64,
        recv_ns: 30,
        send_ns: 40,
    });
    m
}

/// A bridge whose autopilot said armed in OFFBOARD, so that references are forwarded.
fn engaged_bridge() -> Bridge {
    let mut bridge = Bridge::new(BridgeConfig::default()).unwrap();
    let ap = uam_mavlink_link::MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 0,
    };
    bridge.on_message(
        0,
        &ap,
        &uam_mavlink_link::messages::px4_heartbeat(uam_mavlink_link::Px4Mode::Offboard, true),
    );
    bridge
}

#[test]
fn a_future_stamp_does_not_latch_the_hop_tracer() {
    let mut bridge = engaged_bridge();
    let mut t = HopTracer::default();
    // An independent client's reference stamped 10 s ahead (e.g. wall clock).
    let future = body_ref(1, 10_005, [0.0; 3], 0.0);
    let c = bridge.on_reference(5 * MS, stack::reference_of(&future));
    assert!(matches!(c, Checked::Future { .. }));
    t.on_reference(&future, 1_000, &c);
    // The planner's correct reference right after is traced at its first send.
    let ok = body_ref(2, 6, [0.1, 0.0, 0.0], 0.0);
    let c = bridge.on_reference(6 * MS, stack::reference_of(&ok));
    t.on_reference(&ok, 2_000, &c);
    let source = bridge
        .poll(6 * MS)
        .into_iter()
        .find_map(|a| match a {
            Action::SendSetpoint { source, .. } => Some(source),
            _ => None,
        })
        .unwrap();
    assert_eq!(source, SetpointSource::Reference { stamp_ns: 6 * MS });
    let h = t.on_sent(source, 2_500).expect("traced");
    assert_eq!(h.ref_seq, 2);
    // Health: counted with the rejected references, flagged, in the detail.
    let st = bridge.status(6 * MS);
    assert_eq!(st.stats.future, 1);
    let link = uam_mavlink_link::LinkStats::default();
    assert_eq!(stack::health_counters(&st, &link, 0, 0).rejected, 1);
    assert_ne!(stack::health_flags(&st) & stack::FLAG_FUTURE_REFERENCES, 0);
    assert!(stack::health_detail(&st, None).contains("future-refs=1"));
}

#[test]
fn hop_trace_once_per_forwarded_reference() {
    let mut bridge = engaged_bridge();
    let mut t = HopTracer::default();
    let msg = body_ref(41, 5, [0.2, -0.1, 0.05], 0.1);
    let r = stack::reference_of(&msg);
    assert_eq!(r.stamp_ns, 5 * MS);
    assert_eq!(r.setpoint.velocity_enu_mps, [0.2, -0.1, 0.05]);
    assert_eq!(r.setpoint.yaw_rate_radps, 0.1);
    let checked = bridge.on_reference(5 * MS, r);
    t.on_reference(&msg, 1_000, &checked);
    let source = bridge
        .poll(5 * MS)
        .into_iter()
        .find_map(|a| match a {
            Action::SendSetpoint { source, .. } => Some(source),
            _ => None,
        })
        .unwrap();
    assert_eq!(source, SetpointSource::Reference { stamp_ns: 5 * MS });
    let h = t.on_sent(source, 1_500).unwrap();
    assert_eq!(h.sink, NodeId::MavlinkBridge as u64);
    assert_eq!(
        (h.wire_ns, h.ref_seq, h.header.stamp_ns),
        (1_500, 41, 5 * MS)
    );
    let hops = h.header.trace.hops();
    assert_eq!(hops.len(), 3);
    assert_eq!(&hops[..2], msg.header.trace.hops());
    assert_eq!(hops[2].node_id, NodeId::MavlinkBridge as u64);
    assert_eq!((hops[2].recv_ns, hops[2].send_ns), (1_000, 1_500));
    assert_eq!(h.header.trace.trace_id, 77);
    // Repeats of the same reference and hover setpoints get no record.
    assert_eq!(t.on_sent(source, 2_000), None);
    assert_eq!(t.on_sent(SetpointSource::Hover, 2_000), None);
    // An older reference does not replace the pending one; a rejected one is ignored.
    let old = body_ref(42, 4, [0.0; 3], 0.0);
    t.on_reference(&old, 3_000, &Checked::Accepted(stack::reference_of(&old)));
    let nan = body_ref(43, 9, [f64::NAN, 0.0, 0.0], 0.0);
    t.on_reference(&nan, 3_000, &Checked::Rejected);
    assert_eq!(
        t.on_sent(SetpointSource::Reference { stamp_ns: 4 * MS }, 3_100),
        None
    );
    let new = body_ref(44, 6, [0.0; 3], 0.0);
    t.on_reference(&new, 4_000, &Checked::Accepted(stack::reference_of(&new)));
    assert_eq!(
        t.on_sent(SetpointSource::Reference { stamp_ns: 5 * MS }, 4_100),
        None
    );
    let h = t
        .on_sent(SetpointSource::Reference { stamp_ns: 6 * MS }, 4_200)
        .unwrap();
    assert_eq!(h.ref_seq, 44);
}

#[test]
fn health_numbers() {
    let mut bridge = Bridge::new(BridgeConfig::default()).unwrap();
    let _ = bridge.poll(0);
    let bad = stack::reference_of(&body_ref(0, 0, [f64::NAN, 0.0, 0.0], 0.0));
    assert_eq!(bridge.on_reference(0, bad), Checked::Rejected);
    let fast = stack::reference_of(&body_ref(1, 0, [9.0, 0.0, 0.0], 0.0));
    assert!(matches!(bridge.on_reference(0, fast), Checked::Clamped(_)));
    let _ = bridge.poll(MS);
    let status = bridge.status(MS);
    assert!(matches!(status.state, EngagementState::Streaming { .. }));
    assert_eq!(stack::health_state(&status), ServiceState::Degraded);
    assert_eq!(
        stack::health_flags(&status),
        1 | stack::FLAG_AUTOPILOT_LOST | stack::FLAG_STREAMING
    );
    let link = LinkStats {
        rx_garbage_datagrams: 10,
        rx_bad_signature: 2,
        rx_parse_errors: 3,
        tx_errors: 4,
        ..Default::default()
    };
    let c = stack::health_counters(&status, &link, 6, 1);
    // No autopilot seen: the clamped reference was not forwarded (zero
    // velocity goes out at the next period).
    assert_eq!(c.to_slots(), [10, 5, 0, 1, 1, 1, 6, 5]);
    assert_eq!(status.stats.gated, 1);
    assert_eq!((c.dropped_frames, c.acks, c.send_errors), (5, 6, 5));
    let d = stack::health_detail(&status, Some(40112));
    assert_eq!(d, "streaming autopilot-lost port=40112");
    assert_eq!(
        uam_msgs::Text::new(&d).as_str(),
        d,
        "fits the health detail"
    );

    let mut engaged = status;
    engaged.state = EngagementState::Engaged;
    engaged.autopilot_lost = false;
    engaged.streaming = true;
    assert_eq!(stack::health_state(&engaged), ServiceState::Ok);
    assert_eq!(stack::health_flags(&engaged), 4 | stack::FLAG_STREAMING);
    assert_eq!(stack::health_detail(&engaged, None), "engaged");
}

#[test]
fn landed_states_map_to_the_stacks_numbers() {
    use uam_mavlink_link::mavlink::dialects::common::MavLandedState as M;
    for (mav, want) in [
        (M::MAV_LANDED_STATE_UNDEFINED, LandedState::Unknown),
        (M::MAV_LANDED_STATE_ON_GROUND, LandedState::OnGround),
        (M::MAV_LANDED_STATE_IN_AIR, LandedState::InAir),
        (M::MAV_LANDED_STATE_TAKEOFF, LandedState::Takeoff),
        (M::MAV_LANDED_STATE_LANDING, LandedState::Landing),
    ] {
        assert_eq!(stack::landed_state(mav), want);
        // The same numbers as MAVLink's.
        assert_eq!(want as u64, mav as u64);
    }
}

fn extended_sys_state(
    landed: uam_mavlink_link::mavlink::dialects::common::MavLandedState,
) -> uam_mavlink_link::MavMessage {
    use uam_mavlink_link::mavlink::dialects::common::{EXTENDED_SYS_STATE_DATA, MavVtolState};
    uam_mavlink_link::MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        landed_state: landed,
    })
}

#[test]
fn extended_sys_state_reaches_autopilot_state_and_the_heartbeat_keeps_its_own_time() {
    use uam_mavlink_link::mavlink::dialects::common::{LOCAL_POSITION_NED_DATA, MavLandedState};
    use uam_mavlink_link::messages::{px4_current_mode, px4_heartbeat};
    const AP: MavHeader = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 0,
    };
    const OTHER: MavHeader = MavHeader {
        system_id: 99,
        component_id: 1,
        sequence: 0,
    };
    let position = uam_mavlink_link::MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms: 1,
        ..LOCAL_POSITION_NED_DATA::DEFAULT
    });
    let mut b = Bridge::new(BridgeConfig::default()).unwrap();
    let mut change = StateChange::default();
    b.on_message(1_000 * MS, &AP, &px4_heartbeat(Px4Mode::Position, false));
    let s = stack::autopilot_state(b.autopilot(), 1_000 * MS, 200 * MS).unwrap();
    assert_eq!(
        (s.landed_state, s.landed_rx_ns),
        (LandedState::Unknown as u64, 0)
    );
    assert!(change.changed(b.autopilot()));
    // A mode change between heartbeats, then the landed state, then telemetry.
    b.on_message(1_300 * MS, &AP, &px4_current_mode(Px4Mode::Position));
    b.on_message(
        1_400 * MS,
        &AP,
        &extended_sys_state(MavLandedState::MAV_LANDED_STATE_ON_GROUND),
    );
    assert!(
        change.changed(b.autopilot()),
        "a landed state alone is news"
    );
    b.on_message(1_450 * MS, &AP, &position);
    let s = stack::autopilot_state(b.autopilot(), 1_460 * MS, 200 * MS).unwrap();
    assert_eq!(s.header.stamp_ns, 1_450 * MS, "the telemetry's time");
    assert_eq!(
        s.heartbeat_rx_ns,
        1_000 * MS,
        "the heartbeat's own time, neither CURRENT_MODE's nor the telemetry's"
    );
    assert_eq!(s.armed, 0);
    assert_eq!(
        (s.landed_state, s.landed_rx_ns),
        (LandedState::OnGround as u64, 1_400 * MS)
    );
    // Another system's landed state is not taken.
    b.on_message(
        1_500 * MS,
        &OTHER,
        &extended_sys_state(MavLandedState::MAV_LANDED_STATE_IN_AIR),
    );
    let s = stack::autopilot_state(b.autopilot(), 1_500 * MS, 200 * MS).unwrap();
    assert_eq!(
        (s.landed_state, s.landed_rx_ns),
        (LandedState::OnGround as u64, 1_400 * MS)
    );
    // The autopilot's is, with its time; the next heartbeat moves its own.
    b.on_message(
        1_600 * MS,
        &AP,
        &extended_sys_state(MavLandedState::MAV_LANDED_STATE_IN_AIR),
    );
    b.on_message(2_000 * MS, &AP, &px4_heartbeat(Px4Mode::Position, true));
    let s = stack::autopilot_state(b.autopilot(), 2_010 * MS, 200 * MS).unwrap();
    assert_eq!(
        (s.landed_state, s.landed_rx_ns),
        (LandedState::InAir as u64, 1_600 * MS)
    );
    assert_eq!((s.armed, s.heartbeat_rx_ns), (1, 2_000 * MS));
}
