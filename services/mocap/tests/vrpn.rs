//! `uam-mocap` as a process against the simulated VRPN server over real
//! localhost sockets: ENU poses (Z-up world with an offset and a yaw),
//! `tracked` following the server, health, and a reconnection to a new
//! server on the same port.

mod common;

use std::f64::consts::FRAC_PI_2;
use std::sync::Arc;
use std::time::Duration;

use common::{Feeder, Service, Stack, body, near, sets};
use uam_mocap_server::vrpn::VrpnServer;
use uam_msgs::ServiceState;
use uam_test_support::unique_prefix;

const T: Duration = Duration::from_secs(10);

fn feed(server: &Arc<VrpnServer>, frame: Vec<uam_mocap_server::ServedBody>) -> Feeder {
    Feeder::start(Arc::clone(server), frame, |s: &VrpnServer, b| {
        s.publish(b);
    })
}

/// Yaw `deg` about z as a quaternion (x, y, z, w).
fn yaw_quat(deg: f64) -> [f64; 4] {
    let h = deg.to_radians() / 2.0;
    [0.0, 0.0, h.sin(), h.cos()]
}

#[test]
fn vrpn_poses_arrive_in_enu_follow_tracking_and_survive_a_server_restart() {
    let server = Arc::new(VrpnServer::bind(0, ["body", "target"]).expect("bind"));
    let port = server.port();
    let prefix = unique_prefix("mocap-vrpn");
    let stack = Stack::open(&prefix);
    let svc = Service::start(
        &prefix,
        &sets(&[
            "kind=vrpn",
            "host=127.0.0.1",
            &format!("port={port}"),
            "body=body",
            "target=target",
            "world_offset_m=[1.0, 2.0, 0.0]",
            "world_yaw_deg=90",
        ]),
    );
    let feeder = feed(
        &server,
        vec![
            body("body", [0.5, -0.25, 1.0], yaw_quat(30.0), true),
            body("target", [2.0, 0.0, 0.1], [0.0, 0.0, 0.0, 1.0], true),
        ],
    );
    // By hand: Rz(90°) (x, y, z) = (−y, x, z), then + (1, 2, 0); yaw + 90°.
    let want_body = [1.25, 2.5, 1.0];
    let want_body_rpy = [0.0, 0.0, 120f64.to_radians()];
    let b = Stack::wait_pose(&stack.body, T, |m| m.tracked == 1)
        .unwrap_or_else(|last| panic!("no tracked body pose: {last:?}\n{}", svc.err()));
    assert!(near(&b.msg.position_w_m, &want_body, 1e-6), "{:?}", b.msg);
    assert!(near(&b.msg.rpy_rad, &want_body_rpy, 1e-6), "{:?}", b.msg);
    // Stamped on the monotonic clock at receipt (no latency configured),
    // never after it; the trace starts at the mocap node.
    assert!(b.msg.header.stamp_ns <= b.recv_ns, "{:?}", b.msg.header);
    assert!(b.recv_ns - b.msg.header.stamp_ns < 100_000_000);
    let hops = b.msg.header.trace.hops();
    assert_eq!(hops.len(), 1);
    assert_eq!(hops[0].node_id, uam_msgs::NodeId::Mocap as u64);
    let t = Stack::wait_pose(&stack.target, T, |m| m.tracked == 1).expect("target pose");
    assert!(
        near(&t.msg.position_w_m, &[1.0, 4.0, 0.1], 1e-6),
        "{:?}",
        t.msg
    );
    assert!(
        near(&t.msg.rpy_rad, &[0.0, 0.0, FRAC_PI_2], 1e-6),
        "{:?}",
        t.msg
    );
    let h = stack
        .wait_health(ServiceState::Ok, T)
        .unwrap_or_else(|h| panic!("health never Ok: {h:?}"));
    assert!(
        h.detail.as_str().starts_with("vrpn 127.0.0.1"),
        "{:?}",
        h.detail
    );

    // The target is lost: the server stops reporting it, the poses say so.
    feeder.set(vec![
        body("body", [0.5, -0.25, 1.0], yaw_quat(30.0), true),
        body("target", [2.0, 0.0, 0.1], [0.0, 0.0, 0.0, 1.0], false),
    ]);
    Stack::wait_pose(&stack.target, T, |m| m.tracked == 0).expect("untracked target");
    let h = stack
        .wait_health(ServiceState::Degraded, T)
        .expect("degraded");
    assert!(
        h.detail.as_str().contains("target untracked"),
        "{:?}",
        h.detail
    );
    // The body keeps coming, tracked.
    Stack::wait_pose(&stack.body, T, |m| m.tracked == 1).expect("body still tracked");
    feeder.set(vec![
        body("body", [0.5, -0.25, 1.0], yaw_quat(30.0), true),
        body("target", [2.0, 0.0, 0.1], [0.0, 0.0, 0.0, 1.0], true),
    ]);
    Stack::wait_pose(&stack.target, T, |m| m.tracked == 1).expect("target back");

    // The server goes away: health says Error; a new one on the same port
    // is found again.
    feeder.stop();
    drop(server);
    let h = stack
        .wait_health(ServiceState::Error, T)
        .expect("error health");
    assert!(h.detail.as_str().contains("down"), "{:?}", h.detail);
    let server = Arc::new(VrpnServer::bind(port, ["body", "target"]).expect("rebind"));
    let _feeder = feed(
        &server,
        vec![
            body("body", [0.0, 0.0, 2.0], yaw_quat(0.0), true),
            body("target", [2.0, 0.0, 0.1], [0.0, 0.0, 0.0, 1.0], true),
        ],
    );
    let b = Stack::wait_pose(&stack.body, T, |m| {
        m.tracked == 1 && near(&m.position_w_m, &[1.0, 2.0, 2.0], 1e-6)
    })
    .unwrap_or_else(|last| panic!("no pose after the restart: {last:?}\n{}", svc.err()));
    assert!(near(&b.msg.rpy_rad, &[0.0, 0.0, FRAC_PI_2], 1e-6));
    stack.wait_health(ServiceState::Ok, T).expect("ok again");
    let err = svc.err();
    assert!(
        err.contains("lost") && err.contains("reconnecting"),
        "{err}"
    );
}

#[test]
fn an_unknown_body_and_a_wrong_host_are_named_with_their_keys() {
    let server = VrpnServer::bind(0, ["body", "target"]).expect("bind");
    let prefix = unique_prefix("mocap-vrpn-bad");
    let stack = Stack::open(&prefix);
    let svc = Service::start(
        &prefix,
        &sets(&[
            "kind=vrpn",
            "host=127.0.0.1",
            &format!("port={}", server.port()),
            "body=bodyy",
            "target=target",
        ]),
    );
    let want = "mocap.body = \"bodyy\": the server has no rigid body named \"bodyy\" (it offers: body, target)";
    assert!(
        svc.wait_stderr(want, T),
        "stderr lacks `{want}`:\n{}",
        svc.err()
    );
    let h = stack
        .wait_health(ServiceState::Error, T)
        .expect("error health");
    assert!(
        h.detail.as_str().starts_with("vrpn 127.0.0.1 down"),
        "{:?}",
        h.detail
    );
    drop(svc);

    let prefix = unique_prefix("mocap-vrpn-host");
    let svc = Service::start(
        &prefix,
        &sets(&[
            "kind=vrpn",
            "host=nonexistent.invalid",
            "body=body",
            "target=target",
        ]),
    );
    let want =
        "mocap.host = \"nonexistent.invalid\", mocap.port = 3883: cannot reach the vrpn server";
    assert!(
        svc.wait_stderr(want, T),
        "stderr lacks `{want}`:\n{}",
        svc.err()
    );
}

#[test]
fn kind_none_says_so_and_exits_with_status_2() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_uam-mocap"))
        .args(["--ipc-prefix", &unique_prefix("mocap-none")])
        .env_remove("UAM_AIRFRAME")
        .env_remove("NOTIFY_SOCKET")
        .output()
        .expect("run uam-mocap");
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("mocap.kind = \"none\""), "{err}");
    // A bad value is refused at start naming its key.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_uam-mocap"))
        .args(["--ipc-prefix", &unique_prefix("mocap-badset")])
        .args(["--set", "mocap.kind=vicon"])
        .env_remove("UAM_AIRFRAME")
        .output()
        .expect("run uam-mocap");
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("mocap.kind"),
        "{out:?}"
    );
}
