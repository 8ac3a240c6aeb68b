//! `uam-mocap` as a process against the emulated Motive (NatNet 4.1,
//! unicast, Y-up world) over real localhost UDP: ENU poses to 1e-6, the
//! system's latency in the stamps, `tracked` following the server, a
//! reconnection to a new server on the same port, and an unknown body
//! named with its key.

mod common;

use std::f64::consts::FRAC_PI_2;
use std::sync::Arc;
use std::time::Duration;

use common::{Feeder, Service, Stack, body, near, sets};
use uam_mocap_server::natnet::{NatNetServer, NatNetServerConfig};
use uam_msgs::ServiceState;
use uam_test_support::unique_prefix;

const T: Duration = Duration::from_secs(10);

fn server(port: u16) -> Arc<NatNetServer> {
    Arc::new(
        NatNetServer::bind(NatNetServerConfig {
            command_port: port,
            bodies: vec!["body".into(), "target".into()],
            system_latency: Duration::from_millis(5),
            ..NatNetServerConfig::default()
        })
        .expect("bind"),
    )
}

fn feed(server: &Arc<NatNetServer>, frame: Vec<uam_mocap_server::ServedBody>) -> Feeder {
    Feeder::start(Arc::clone(server), frame, |s: &NatNetServer, b| {
        let _ = s.publish(b);
    })
}

/// +90° about the Y (up) axis: the body faces mocap −z.
fn yaw90_y_up() -> [f64; 4] {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    [0.0, h, 0.0, h]
}

/// 0.5 rad about the mocap x axis (single precision, as NatNet sends it).
fn roll_half() -> [f64; 4] {
    [0.25f64.sin(), 0.0, 0.0, 0.25f64.cos()]
}

fn frame(target_tracked: bool) -> Vec<uam_mocap_server::ServedBody> {
    vec![
        // Values exact in single precision.
        body("body", [0.5, 1.25, -0.75], yaw90_y_up(), true),
        body("target", [-1.0, 0.5, 2.0], roll_half(), target_tracked),
    ]
}

#[test]
fn natnet_y_up_poses_arrive_in_enu_with_latency_follow_tracking_and_reconnect() {
    let srv = server(0);
    let port = srv.command_port();
    let prefix = unique_prefix("mocap-natnet");
    let stack = Stack::open(&prefix);
    let svc = Service::start(
        &prefix,
        &sets(&[
            "kind=natnet",
            "host=127.0.0.1",
            &format!("command_port={port}"),
            "up_axis=y",
            "body=body",
            "target=target",
            "latency_ms=3",
        ]),
    );
    let feeder = feed(&srv, frame(true));
    // By hand: (x, y, z) Y-up → (x, −z, y) ENU; +90° about up is yaw +90°;
    // a rotation about x stays a roll.
    let b = Stack::wait_pose(&stack.body, T, |m| m.tracked == 1)
        .unwrap_or_else(|last| panic!("no tracked body pose: {last:?}\n{}", svc.err()));
    assert!(
        near(&b.msg.position_w_m, &[0.5, 0.75, 1.25], 1e-6),
        "{:?}",
        b.msg
    );
    assert!(
        near(&b.msg.rpy_rad, &[0.0, 0.0, FRAC_PI_2], 1e-6),
        "{:?}",
        b.msg
    );
    // Stamp: receipt minus the server's 5 ms and the configured 3 ms.
    let age = b.recv_ns.saturating_sub(b.msg.header.stamp_ns);
    assert!(b.msg.header.stamp_ns < b.recv_ns);
    assert!((8_000_000..200_000_000).contains(&age), "age {age} ns");
    let trace = &b.msg.header.trace;
    assert_eq!(trace.hops()[0].node_id, uam_msgs::NodeId::Mocap as u64);
    assert!(trace.hops()[0].send_ns.saturating_sub(trace.origin_ns) >= 8_000_000);
    let t = Stack::wait_pose(&stack.target, T, |m| m.tracked == 1).expect("target pose");
    assert!(
        near(&t.msg.position_w_m, &[-1.0, -2.0, 0.5], 1e-6),
        "{:?}",
        t.msg
    );
    assert!(near(&t.msg.rpy_rad, &[0.5, 0.0, 0.0], 1e-6), "{:?}", t.msg);
    stack.wait_health(ServiceState::Ok, T).expect("ok health");

    // Motive reports the target lost.
    feeder.set(frame(false));
    Stack::wait_pose(&stack.target, T, |m| m.tracked == 0).expect("untracked target");
    stack
        .wait_health(ServiceState::Degraded, T)
        .expect("degraded");
    feeder.set(frame(true));
    Stack::wait_pose(&stack.target, T, |m| m.tracked == 1).expect("target back");

    // Motive restarts on the same port.
    feeder.stop();
    drop(srv);
    stack
        .wait_health(ServiceState::Error, T)
        .expect("error health");
    let srv = server(port);
    let _feeder = feed(
        &srv,
        vec![
            body("body", [0.0, 2.0, 0.0], [0.0, 0.0, 0.0, 1.0], true),
            body("target", [-1.0, 0.5, 2.0], roll_half(), true),
        ],
    );
    let b = Stack::wait_pose(&stack.body, T, |m| {
        m.tracked == 1 && near(&m.position_w_m, &[0.0, 0.0, 2.0], 1e-6)
    })
    .unwrap_or_else(|last| panic!("no pose after the restart: {last:?}\n{}", svc.err()));
    assert!(near(&b.msg.rpy_rad, &[0.0; 3], 1e-6));
}

#[test]
fn an_unknown_rigid_body_is_named_with_its_key() {
    let srv = server(0);
    let prefix = unique_prefix("mocap-natnet-bad");
    let svc = Service::start(
        &prefix,
        &sets(&[
            "kind=natnet",
            "host=127.0.0.1",
            &format!("command_port={}", srv.command_port()),
            "body=body",
            "target=cup",
        ]),
    );
    let want = "mocap.target = \"cup\": the server has no rigid body named \"cup\" (it offers: body, target)";
    assert!(
        svc.wait_stderr(want, T),
        "stderr lacks `{want}`:\n{}",
        svc.err()
    );
}
