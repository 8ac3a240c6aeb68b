//! The real NatNet client against the emulated Motive over real localhost
//! UDP, unicast and multicast, NatNet 4.1 and 3.1.

use std::net::{Ipv4Addr, UdpSocket};
use std::time::{Duration, Instant};

use uam_mocap_proto::natnet::{NatNetClient, NatNetConfig, Version};
use uam_mocap_proto::{BodySample, ClientError, MocapClient};
use uam_mocap_server::ServedBody;
use uam_mocap_server::natnet::{NatNetServer, NatNetServerConfig};

fn body(name: &str, p: [f64; 3], q: [f64; 4], tracked: bool) -> ServedBody {
    ServedBody {
        name: name.into(),
        position_m: p,
        quat_xyzw: q,
        tracked,
    }
}

/// The watched bodies of the pose tests, in another order than the ids.
const W: &[&str] = &["arm", "drone"];

const Q: [f64; 4] = [0.1, -0.2, 0.3, 0.927_361_8];

fn client_cfg(port: u16, bodies: &[&str]) -> NatNetConfig {
    NatNetConfig {
        server: "127.0.0.1".into(),
        command_port: port,
        local_interface: Ipv4Addr::LOCALHOST,
        bodies: bodies.iter().map(|s| s.to_string()).collect(),
        connect_timeout: Duration::from_secs(2),
        silence_timeout: Duration::from_millis(400),
        keepalive_interval: Duration::from_millis(100),
        ..NatNetConfig::default()
    }
}

/// Publishes `bodies` and polls until a poll's samples are those of a frame
/// of them (frames of earlier publications may still be queued): one sample
/// per watched body, each with the served `tracked` flag and, when tracked,
/// the served position.
fn exchange(
    server: &NatNetServer,
    client: &mut NatNetClient,
    bodies: &[ServedBody],
    watched: &[&str],
) -> Vec<BodySample> {
    let start = Instant::now();
    loop {
        assert!(
            start.elapsed() < Duration::from_secs(3),
            "no matching samples within 3 s"
        );
        server.publish(bodies).expect("publish");
        let mut out = Vec::new();
        client
            .poll(Duration::from_millis(20), &mut out)
            .expect("poll");
        let expected: Vec<(usize, &ServedBody)> = bodies
            .iter()
            .filter_map(|b| watched.iter().position(|w| *w == b.name).map(|i| (i, b)))
            .collect();
        let matches = !out.is_empty()
            && out.len() == expected.len()
            && expected.iter().all(|(i, b)| {
                out.iter().any(|s| {
                    s.body == *i
                        && s.tracked == b.tracked
                        && (!b.tracked || s.position_m == b.position_m.map(|x| f64::from(x as f32)))
                })
            });
        if matches {
            return out;
        }
    }
}

fn check_poses_and_tracking(server: &NatNetServer, client: &mut NatNetClient) {
    // Watched in another order than the server's ids.
    let p_drone = [1.234_567_890_1, -2.5, 0.333_333_333_3];
    let p_arm = [0.1, 0.2, -0.3];
    let frame = [
        body("drone", p_drone, Q, true),
        body("arm", p_arm, [0.0, 0.0, 0.0, 1.0], true),
    ];
    let out = exchange(server, client, &frame, W);
    assert_eq!(out.len(), 2, "{out:?}");
    let arm = out.iter().find(|s| s.body == 0).expect("arm sample");
    let drone = out.iter().find(|s| s.body == 1).expect("drone sample");
    // Exact to f32 precision: the wire carries f32.
    assert_eq!(drone.position_m, p_drone.map(|x| f64::from(x as f32)));
    assert_eq!(drone.quat_xyzw, Q.map(|x| f64::from(x as f32)));
    assert_eq!(arm.position_m, p_arm.map(|x| f64::from(x as f32)));
    assert!(drone.tracked && arm.tracked);
    let err = drone.mean_error_m.expect("mean error");
    assert!((err - 0.0002).abs() < 1e-9, "{err}");
    let lat = drone.system_latency_s.expect("latency");
    assert!((lat - 0.005).abs() < 1e-9, "{lat}");
    let f1 = drone.frame.expect("frame number");

    // The drone is lost: tracked false, the last tracked pose, error 0.
    let lost = [
        body("drone", [9.0, 9.0, 9.0], Q, false),
        body("arm", p_arm, [0.0, 0.0, 0.0, 1.0], true),
    ];
    let out = exchange(server, client, &lost, W);
    let drone = out.iter().find(|s| s.body == 1).expect("drone sample");
    assert!(!drone.tracked);
    assert_eq!(drone.position_m, p_drone.map(|x| f64::from(x as f32)));
    assert_eq!(drone.mean_error_m, Some(0.0));
    assert!(drone.frame.expect("frame number") > f1);
    assert!(out.iter().find(|s| s.body == 0).is_some_and(|s| s.tracked));
    let stats = client.stats();
    assert!(stats.untracked >= 1);
    assert!(stats.frames >= 2);
    assert_eq!(stats.decode_errors, 0);

    // Tracked again.
    let out = exchange(server, client, &frame, W);
    assert!(out.iter().all(|s| s.tracked));
}

fn unicast_case(version: Version) {
    let server = NatNetServer::bind(NatNetServerConfig {
        version,
        bodies: vec!["drone".into(), "arm".into()],
        ..NatNetServerConfig::default()
    })
    .expect("server");
    let mut client = NatNetClient::connect(client_cfg(server.command_port(), &["arm", "drone"]))
        .expect("connect");
    assert_eq!(client.server_info().natnet_version, version);
    assert_eq!(client.server_info().app_name, "Motive");
    check_poses_and_tracking(&server, &mut client);
}

#[test]
fn unicast_4_1_poses_and_tracking() {
    unicast_case(Version::V4_1);
}

#[test]
fn unicast_3_1_poses_and_tracking() {
    unicast_case(Version::V3_1);
}

/// A free UDP port (bound and released).
fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("free port")
}

fn multicast_case(version: Version, group: Ipv4Addr) {
    let data_port = free_port();
    let server = NatNetServer::bind(NatNetServerConfig {
        version,
        data_port,
        multicast_group: Some(group),
        bodies: vec!["drone".into(), "arm".into()],
        ..NatNetServerConfig::default()
    })
    .expect("server");
    let cfg = NatNetConfig {
        multicast_group: group.to_string(),
        data_port,
        ..client_cfg(server.command_port(), &["arm", "drone"])
    };
    let mut client = match NatNetClient::connect(cfg.clone()) {
        Ok(c) => c,
        Err(e @ ClientError::Io { .. }) => {
            println!("SKIPPED: multicast on loopback is not available here: {e}");
            return;
        }
        Err(e) => panic!("connect: {e}"),
    };
    // Probe: does a multicast frame reach us at all?
    let mut out = Vec::new();
    let start = Instant::now();
    while out.is_empty() && start.elapsed() < Duration::from_secs(1) {
        server
            .publish(&[body("arm", [0.0; 3], [0.0, 0.0, 0.0, 1.0], true)])
            .expect("publish");
        if let Err(e) = client.poll(Duration::from_millis(20), &mut out) {
            println!("SKIPPED: multicast on loopback delivers nothing here: {e}");
            return;
        }
    }
    if out.is_empty() {
        println!("SKIPPED: multicast on loopback delivers nothing here");
        return;
    }
    // A second client on the same host shares the group and port.
    let mut second = NatNetClient::connect(cfg).expect("second multicast client");
    check_poses_and_tracking(&server, &mut client);
    let out = exchange(
        &server,
        &mut second,
        &[body("drone", [1.0, 2.0, 3.0], Q, true)],
        W,
    );
    assert_eq!(out[0].position_m, [1.0, 2.0, 3.0]);
    // Multicast clients are not unicast destinations.
    assert!(server.clients().len() >= 2);
}

#[test]
fn multicast_4_1_poses_and_tracking() {
    multicast_case(Version::V4_1, Ipv4Addr::new(239, 255, 42, 101));
}

#[test]
fn multicast_3_1_poses_and_tracking() {
    multicast_case(Version::V3_1, Ipv4Addr::new(239, 255, 42, 102));
}

#[test]
fn unknown_body_names_what_is_offered() {
    let server = NatNetServer::bind(NatNetServerConfig {
        bodies: vec!["drone".into(), "arm".into()],
        ..NatNetServerConfig::default()
    })
    .expect("server");
    match NatNetClient::connect(client_cfg(server.command_port(), &["drone", "payload"])) {
        Err(ClientError::UnknownBody { name, offered }) => {
            assert_eq!(name, "payload");
            assert_eq!(offered, "drone, arm");
        }
        other => panic!("expected UnknownBody, got {other:?}"),
    }
}

#[test]
fn no_server_is_a_clear_error_naming_host_and_port() {
    let port = free_port();
    let start = Instant::now();
    let cfg = NatNetConfig {
        connect_timeout: Duration::from_millis(500),
        ..client_cfg(port, &["drone"])
    };
    match NatNetClient::connect(cfg) {
        Err(e @ ClientError::Silent { .. }) => {
            let text = e.to_string();
            assert!(text.contains(&format!("127.0.0.1:{port}")), "{text}");
        }
        other => panic!("expected Silent, got {other:?}"),
    }
    assert!(start.elapsed() < Duration::from_secs(2));
}

#[test]
fn server_gone_is_silent_and_a_restarted_server_serves_a_new_client() {
    let cfg = NatNetServerConfig {
        bodies: vec!["drone".into()],
        ..NatNetServerConfig::default()
    };
    let server = NatNetServer::bind(cfg.clone()).expect("server");
    let port = server.command_port();
    let mut client = NatNetClient::connect(client_cfg(port, &["drone"])).expect("connect");
    exchange(
        &server,
        &mut client,
        &[body("drone", [1.0; 3], Q, true)],
        &["drone"],
    );
    drop(server);

    let start = Instant::now();
    let mut out = Vec::new();
    let err = loop {
        assert!(
            start.elapsed() < Duration::from_secs(2),
            "no Silent within 2 s"
        );
        if let Err(e) = client.poll(Duration::from_millis(50), &mut out) {
            break e;
        }
    };
    assert!(matches!(err, ClientError::Silent { .. }), "{err:?}");
    // Silence limit 400 ms after the last frame.
    assert!(start.elapsed() < Duration::from_millis(900));

    let server = NatNetServer::bind(NatNetServerConfig {
        command_port: port,
        ..cfg
    })
    .expect("restarted server on the same port");
    let mut client = NatNetClient::connect(client_cfg(port, &["drone"])).expect("reconnect");
    let out = exchange(
        &server,
        &mut client,
        &[body("drone", [2.0; 3], Q, true)],
        &["drone"],
    );
    assert_eq!(out[0].position_m, [2.0; 3]);
}

#[test]
fn garbage_is_counted_and_the_next_frame_decodes() {
    let server = NatNetServer::bind(NatNetServerConfig {
        bodies: vec!["drone".into()],
        ..NatNetServerConfig::default()
    })
    .expect("server");
    let mut client =
        NatNetClient::connect(client_cfg(server.command_port(), &["drone"])).expect("connect");
    let to = client.local_addr().expect("client address");
    let junk = UdpSocket::bind("127.0.0.1:0").expect("junk socket");
    // Garbage, a truncated frame header, a length beyond the datagram.
    for d in [
        &[0xff_u8, 0xff, 1, 2, 3][..],
        &[7, 0, 0],
        &[7, 0, 200, 0, 1, 2],
    ] {
        junk.send_to(d, to).expect("send junk");
    }
    let mut out = Vec::new();
    let start = Instant::now();
    while client.stats().decode_errors < 3 {
        assert!(start.elapsed() < Duration::from_secs(2), "junk not counted");
        client
            .poll(Duration::from_millis(20), &mut out)
            .expect("poll");
    }
    let out = exchange(
        &server,
        &mut client,
        &[body("drone", [3.0; 3], Q, true)],
        &["drone"],
    );
    assert_eq!(out[0].position_m, [3.0; 3]);
    assert_eq!(client.stats().decode_errors, 3);
}

#[test]
fn a_body_added_later_is_found_after_the_model_changes() {
    let server = NatNetServer::bind(NatNetServerConfig {
        bodies: vec!["drone".into()],
        ..NatNetServerConfig::default()
    })
    .expect("server");
    let mut client =
        NatNetClient::connect(client_cfg(server.command_port(), &["drone"])).expect("connect");
    let before = server.modeldef_requests();
    // "late" gets id 2; the client asks for the model again (at most every
    // 500 ms) and keeps going.
    let start = Instant::now();
    while server.modeldef_requests() == before {
        assert!(start.elapsed() < Duration::from_secs(3), "no new request");
        exchange(
            &server,
            &mut client,
            &[
                body("late", [5.0; 3], Q, true),
                body("drone", [4.0; 3], Q, true),
            ],
            &["drone"],
        );
    }
    let out = exchange(
        &server,
        &mut client,
        &[body("drone", [4.0; 3], Q, true)],
        &["drone"],
    );
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].body, 0);
    assert!(server.modeldef_requests() > before);
}
