//! Only authenticated MAVLink moves the vehicle: the real bridge binary,
//! signing with a 0600 key file, against the emulated autopilot signing as
//! PX4 does, over loopback UDP, with an attacker on the same network.
//!
//! - forged heartbeats (unsigned, or signed with another key) claiming
//!   armed + OFFBOARD from system 1 / component 1 during a pilot override
//!   re-engage nothing: no non-zero setpoint reaches the autopilot, the
//!   engagement state stays, and the drops show in the bridge's health;
//! - on a `udpin` link, a heartbeat of another system (99), even correctly
//!   signed, redirects nothing: setpoints keep going to the autopilot and
//!   the other system receives none;
//! - a SIGTERM to the bridge: the last setpoint the autopilot receives is
//!   zero velocity.

mod common;

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use common::*;
use uam_mavlink_link::messages::px4_heartbeat;
use uam_mavlink_link::{LinkConfig, MavLink, MavMessage, Px4Mode, SigningSettings};
use uam_msgs::{BodyVelocityRef, Health, ServiceState, counters, topics};
use uam_px4_emu::{EmulatedAutopilot, EmulatorConfig, PilotAction, PlantState, WallClock};
use uam_runtime::{Ipc, Publisher, Subscriber};

const BRIDGE: &str = env!("CARGO_BIN_EXE_uam-mavlink-bridge");
const ENTRY: &str = "child_entry";
const LONG: Duration = Duration::from_secs(15);

#[test]
fn child_entry() {
    if std::env::var("UAM_TEST_CHILD").as_deref() == Ok("refgen") {
        refgen_main();
    }
}

/// The vehicle, the bridge, the reference generator and the bridge's health.
struct Rig {
    vehicle: Vehicle,
    bridge: ChildGuard,
    _refgen: ChildGuard,
    cmd: Publisher<BodyVelocityRef>,
    health_sub: Subscriber<Health>,
    health: Option<Health>,
    _ipc: Ipc,
}

impl Rig {
    /// Starts everything, engages as the pilot and streams `v` (ENU, m/s).
    fn engaged(name: &str, v: [f64; 3]) -> Self {
        let prefix = unique_prefix(name);
        let ipc = Ipc::new("test-parent", &prefix).unwrap();
        let vehicle = Vehicle::start(PlantState::default());
        let bridge = spawn_bridge(BRIDGE, &prefix, vehicle.port(), &[]);
        let mut rig = Self {
            cmd: ipc.publisher(&command_topic()).unwrap(),
            health_sub: ipc.subscriber(&topics::health("mavlink-bridge")).unwrap(),
            _refgen: spawn_child(ENTRY, "refgen", &prefix, &[]),
            _ipc: ipc,
            vehicle,
            bridge,
            health: None,
        };
        let mut n = 0u32;
        let ok = rig.until(LONG, v, |r| {
            n += 1;
            if n.is_multiple_of(100) {
                r.vehicle.pilot_engage();
            }
            let c = r.vehicle.handle.command();
            c.mode == Px4Mode::Offboard && c.armed && near(c.setpoint.velocity_enu_mps, v)
        });
        assert!(ok, "not engaged: {:?}", rig.vehicle.handle.status());
        rig
    }

    fn pump(&mut self, v: [f64; 3]) {
        self.cmd
            .publish(BodyVelocityRef {
                velocity_w_mps: v,
                ..Default::default()
            })
            .unwrap();
        while let Some(r) = self.health_sub.receive() {
            self.health = Some(r.msg);
        }
    }

    /// Pumps every 2 ms until `f` holds (true) or `timeout` passes (false).
    fn until(
        &mut self,
        timeout: Duration,
        v: [f64; 3],
        mut f: impl FnMut(&mut Self) -> bool,
    ) -> bool {
        let start = Instant::now();
        loop {
            self.pump(v);
            if f(self) {
                return true;
            }
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn health(&self) -> Health {
        self.health.expect("health of the bridge")
    }

    /// The bridge's local UDP port, from its health detail.
    fn bridge_port(&self) -> u16 {
        let h = self.health();
        let d = h.detail.as_str().to_string();
        d.split("port=")
            .nth(1)
            .and_then(|p| p.split_whitespace().next())
            .and_then(|p| p.parse().ok())
            .unwrap_or_else(|| panic!("no port in health detail {d:?}"))
    }
}

/// Equal to float precision (the wire carries f32).
fn near(a: [f64; 3], b: [f64; 3]) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() < 1e-6)
}

/// The bad-signature count of a health detail (`bad-signature=N`), 0 if absent.
fn bad_signatures(h: &Health) -> u64 {
    h.detail
        .as_str()
        .split("bad-signature=")
        .nth(1)
        .and_then(|p| p.split_whitespace().next())
        .and_then(|p| p.parse().ok())
        .unwrap_or(0)
}

/// During a pilot override, `attacker` (system 1, component 1) floods the
/// bridge with heartbeats saying armed + OFFBOARD: nothing re-engages.
fn forged_heartbeats_reengage_nothing(name: &str, signing: Option<SigningSettings>) {
    let v = [0.3, 0.0, 0.0];
    let mut rig = Rig::engaged(name, v);
    // The pilot takes over: POSITION. The bridge sends zero from now on.
    rig.vehicle
        .handle
        .pilot(PilotAction::SetMode(Px4Mode::Position));
    let ok = rig.until(LONG, v, |r| {
        let s = r.vehicle.handle.status();
        s.command.mode == Px4Mode::Position
            && s.wire_setpoint
                .is_some_and(|(_, sp)| sp.velocity_enu_mps == [0.0; 3])
            && r.health.is_some_and(|h| h.flags & 0xff != 4)
    });
    assert!(ok, "override not seen: {:?}", rig.vehicle.handle.status());
    rig.until(Duration::from_millis(300), v, |_| false);
    let state_before = rig.health().flags & 0xff;
    let mut cfg = LinkConfig::new(format!("udpout:127.0.0.1:{}", rig.bridge_port()), 1, 1);
    cfg.signing = signing;
    let attacker = MavLink::open(&cfg).unwrap();
    let forged = px4_heartbeat(Px4Mode::Offboard, true);
    let mut sent = 0u64;
    let mut moved = None;
    let start = Instant::now();
    while start.elapsed() < Duration::from_millis(2_000) {
        attacker.send(&forged).unwrap();
        sent += 1;
        rig.until(Duration::from_millis(10), v, |_| false);
        let s = rig.vehicle.handle.status();
        if let Some((_, sp)) = s.wire_setpoint
            && sp.velocity_enu_mps != [0.0; 3]
        {
            moved = Some(sp);
        }
        assert_eq!(s.command.mode, Px4Mode::Position);
    }
    assert_eq!(
        moved, None,
        "a forged heartbeat let a non-zero setpoint through"
    );
    let h = rig.health();
    assert_eq!(
        h.flags & 0xff,
        state_before,
        "engagement changed: {}",
        h.detail.as_str()
    );
    assert!(
        !h.detail.as_str().starts_with("engaged"),
        "{}",
        h.detail.as_str()
    );
    assert_ne!(
        h.state,
        ServiceState::Ok as u64,
        "engaged again: {}",
        h.detail.as_str()
    );
    // Each forged frame dropped and counted: in the detail and the
    // dropped-frames counter.
    let ok = rig.until(Duration::from_secs(2), v, |r| {
        r.health.is_some_and(|h| bad_signatures(&h) >= sent)
    });
    assert!(
        ok,
        "{sent} forged frames, health {}",
        rig.health().detail.as_str()
    );
    let dropped = counters::MavlinkBridge::from_slots(rig.health().counters).dropped_frames;
    assert!(dropped >= sent, "dropped_frames {dropped} < {sent}");
}

#[test]
fn unsigned_heartbeats_during_an_override_reengage_nothing() {
    forged_heartbeats_reengage_nothing("unsigned", None);
}

#[test]
fn heartbeats_signed_with_another_key_during_an_override_reengage_nothing() {
    forged_heartbeats_reengage_nothing("wrongkey", Some(SigningSettings::with_key([0x5C; 32], 0)));
}

#[test]
fn a_heartbeat_from_another_system_redirects_nothing() {
    // The bridge listens (udpin) as the shipped airframe does; the autopilot
    // pushes to it, as PX4 does on its companion link.
    let port = {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.local_addr().unwrap().port()
    };
    let prefix = unique_prefix("sys99");
    let ipc = Ipc::new("test-parent", &prefix).unwrap();
    let mut cmd = ipc.publisher(&command_topic()).unwrap();
    let ap = EmulatedAutopilot::spawn(
        &signed(LinkConfig::new(format!("udpout:127.0.0.1:{port}"), 1, 1)),
        EmulatorConfig::no_ev_needed(),
        std::sync::Arc::new(WallClock::new()),
    )
    .unwrap();
    let url = format!("mavlink.url=udpin:127.0.0.1:{port}");
    let _bridge = spawn_bridge(BRIDGE, &prefix, 9, &["--set", &url]);
    let _refgen = spawn_child(ENTRY, "refgen", &prefix, &[]);
    let handle = ap.handle();
    let setpoints = || handle.status().stats.setpoints;
    let publish = |cmd: &mut Publisher<BodyVelocityRef>| {
        cmd.publish(BodyVelocityRef {
            velocity_w_mps: [0.2, 0.0, 0.0],
            ..Default::default()
        })
        .unwrap()
    };
    let ok = wait_for(LONG, || {
        publish(&mut cmd);
        (setpoints() > 20).then_some(())
    });
    assert!(ok.is_some(), "the bridge never streamed to the autopilot");
    // Another system with the right key (a ground station on the same
    // network, say): accepted by the link, but not the autopilot.
    let mut cfg = LinkConfig::new(format!("udpout:127.0.0.1:{port}"), 99, 1);
    cfg.signing = Some(SigningSettings::with_key(test_key().1, 2));
    let other = MavLink::open(&cfg).unwrap();
    for _ in 0..20 {
        other.send(&px4_heartbeat(Px4Mode::Offboard, true)).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    let before = setpoints();
    let start = Instant::now();
    let mut to_other = 0;
    while start.elapsed() < Duration::from_millis(1_000) {
        publish(&mut cmd);
        other.send(&px4_heartbeat(Px4Mode::Offboard, true)).unwrap();
        while let Ok(Some((_, m))) = other.recv_timeout(Duration::from_millis(5)) {
            if matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)) {
                to_other += 1;
            }
        }
    }
    assert_eq!(to_other, 0, "system 99 received setpoints");
    assert_eq!(other.stats().rx_messages, 0, "system 99 received anything");
    let after = setpoints();
    assert!(
        after >= before + 20,
        "the autopilot stopped receiving setpoints: {before} → {after}"
    );
}

#[test]
fn a_stopped_bridge_leaves_the_autopilot_a_zero_setpoint() {
    let v = [0.4, -0.2, 0.1];
    let mut rig = Rig::engaged("sigterm", v);
    rig.until(Duration::from_millis(200), v, |_| false);
    let (_, sp) = rig.vehicle.handle.status().wire_setpoint.unwrap();
    assert!(
        near(sp.velocity_enu_mps, v),
        "streaming {sp:?} before the stop"
    );
    let setpoints = rig.vehicle.handle.status().stats.setpoints;
    let status = rig.bridge.terminate(Duration::from_secs(5));
    assert!(
        status.is_some_and(|s| s.success()),
        "bridge exit: {status:?}"
    );
    std::thread::sleep(Duration::from_millis(100));
    let s = rig.vehicle.handle.status();
    assert!(s.stats.setpoints > setpoints);
    let (_, last) = s.wire_setpoint.unwrap();
    assert_eq!(last.velocity_enu_mps, [0.0; 3], "last setpoint {last:?}");
    assert_eq!(last.yaw_rate_radps, 0.0);
    assert_eq!(s.command.setpoint.velocity_enu_mps, [0.0; 3]);
}
