//! A real `VrpnClient` against the real `VrpnServer` over localhost sockets,
//! in both connection modes.

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use uam_mocap_proto::vrpn::{ConnectMode, VrpnClient, VrpnConfig};
use uam_mocap_proto::{BodySample, ClientError, MocapClient};
use uam_mocap_server::ServedBody;
use uam_mocap_server::vrpn::VrpnServer;

const MODES: [ConnectMode; 2] = [ConnectMode::Tcp, ConnectMode::UdpRequest];

fn config(port: u16, mode: ConnectMode, trackers: &[&str]) -> VrpnConfig {
    let mut c = VrpnConfig::new("127.0.0.1", trackers.iter().copied());
    c.port = port;
    c.mode = mode;
    c
}

fn body(name: &str, k: f64, tracked: bool) -> ServedBody {
    let h = (0.3 * k).sin();
    let n = (1.0 - h * h).sqrt();
    ServedBody {
        name: name.to_string(),
        position_m: [1.0 + 1e-3 * k, -2.5 / 3.0, 0.1 * k],
        quat_xyzw: [0.0, 0.0, h, n],
        tracked,
    }
}

/// Publishes a frame every 5 ms and polls until `want` says the samples so
/// far are enough, or two seconds pass.
fn pump(
    server: &VrpnServer,
    client: &mut VrpnClient,
    frame: impl Fn(u32) -> Vec<ServedBody>,
    want: impl Fn(&[BodySample]) -> bool,
) -> Vec<BodySample> {
    let mut got = Vec::new();
    let end = Instant::now() + Duration::from_secs(2);
    let mut k = 0;
    while Instant::now() < end && !want(&got) {
        server.publish(&frame(k));
        k += 1;
        client
            .poll(Duration::from_millis(5), &mut got)
            .expect("poll");
    }
    got
}

fn wait_for(what: &str, cond: impl Fn() -> bool) {
    let end = Instant::now() + Duration::from_secs(2);
    while !cond() {
        assert!(Instant::now() < end, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn poses_arrive_exact_in_both_modes() {
    for mode in MODES {
        let server = VrpnServer::bind(0, ["body", "target"]).unwrap();
        let mut client =
            VrpnClient::connect(config(server.port(), mode, &["target", "body"])).unwrap();
        assert_eq!(
            client.offered(),
            vec!["body".to_string(), "target".to_string()]
        );
        assert_eq!(client.uses_udp(), mode == ConnectMode::UdpRequest);
        if mode == ConnectMode::UdpRequest {
            wait_for("the UDP channel", || server.udp_clients() == 1);
        }
        let frame = |k: u32| {
            vec![
                body("body", 7.0, true),
                body("target", f64::from(k % 3), true),
            ]
        };
        let got = pump(&server, &mut client, frame, |s| {
            s.iter().filter(|s| s.tracked && s.body == 0).count() >= 3
                && s.iter().any(|s| s.tracked && s.body == 1)
        });
        let want = body("body", 7.0, true);
        let b: Vec<_> = got.iter().filter(|s| s.tracked && s.body == 1).collect();
        assert!(!b.is_empty(), "{mode:?}: no body samples");
        for s in &b {
            for i in 0..3 {
                assert!((s.position_m[i] - want.position_m[i]).abs() <= 1e-12);
            }
            for i in 0..4 {
                assert!((s.quat_xyzw[i] - want.quat_xyzw[i]).abs() <= 1e-12);
            }
            assert_eq!(
                (s.mean_error_m, s.system_latency_s, s.frame),
                (None, None, None)
            );
        }
        let t: Vec<_> = got.iter().filter(|s| s.tracked && s.body == 0).collect();
        assert!(
            t.iter()
                .all(|s| { (0..3).any(|k| (s.position_m[2] - 0.1 * f64::from(k)).abs() <= 1e-12) })
        );
        let st = client.stats();
        assert!(st.frames >= 4, "{mode:?}: {st:?}");
        assert_eq!(st.decode_errors, 0);
    }
}

#[test]
fn unknown_tracker_is_named_with_what_the_server_offers() {
    for mode in MODES {
        let server = VrpnServer::bind(0, ["body", "target"]).unwrap();
        let t0 = Instant::now();
        match VrpnClient::connect(config(server.port(), mode, &["body", "drone"])) {
            Err(ClientError::UnknownBody { name, offered }) => {
                assert_eq!(name, "drone");
                assert_eq!(offered, "body, target");
            }
            other => panic!("{mode:?}: expected UnknownBody, got {other:?}"),
        }
        assert!(t0.elapsed() < Duration::from_secs(2));
    }
}

#[test]
fn untracked_body_gives_untracked_samples_after_the_timeout() {
    for mode in MODES {
        let server = VrpnServer::bind(0, ["body", "target"]).unwrap();
        let mut cfg = config(server.port(), mode, &["body", "target"]);
        cfg.untracked_after = Duration::from_millis(40);
        let mut client = VrpnClient::connect(cfg).unwrap();
        let frame = |_| vec![body("body", 1.0, true), body("target", 2.0, false)];
        let got = pump(&server, &mut client, frame, |s| {
            s.iter().filter(|s| s.body == 1 && !s.tracked).count() >= 3
        });
        assert!(
            got.iter().filter(|s| s.body == 1).all(|s| !s.tracked),
            "{mode:?}"
        );
        assert!(got.iter().any(|s| s.body == 0 && s.tracked));
        // The body sent every 5 ms never times out.
        let first_untracked_body = got.iter().position(|s| s.body == 0 && !s.tracked);
        let first_tracked_body = got.iter().position(|s| s.body == 0 && s.tracked);
        if let (Some(u), Some(t)) = (first_untracked_body, first_tracked_body) {
            assert!(u < t, "{mode:?}: body untracked after it was tracked");
        }
        assert!(client.stats().untracked >= 3);
    }
}

#[test]
fn no_data_at_all_still_reports_untracked_at_the_configured_interval() {
    let server = VrpnServer::bind(0, ["body"]).unwrap();
    let mut cfg = config(server.port(), ConnectMode::Tcp, &["body"]);
    cfg.untracked_after = Duration::from_millis(50);
    let mut client = VrpnClient::connect(cfg).unwrap();
    let t0 = Instant::now();
    let mut got = Vec::new();
    while got.len() < 4 && t0.elapsed() < Duration::from_secs(2) {
        client.poll(Duration::from_millis(100), &mut got).unwrap();
    }
    let dt = t0.elapsed();
    assert_eq!(got.len(), 4);
    assert!(got.iter().all(|s| !s.tracked && s.body == 0));
    assert!(
        dt >= Duration::from_millis(150) && dt < Duration::from_millis(400),
        "{dt:?}"
    );
}

#[test]
fn dropped_server_is_an_error_and_a_new_server_on_the_port_serves_a_new_client() {
    for mode in MODES {
        let server = VrpnServer::bind(0, ["body"]).unwrap();
        let port = server.port();
        let mut client = VrpnClient::connect(config(port, mode, &["body"])).unwrap();
        let got = pump(
            &server,
            &mut client,
            |_| vec![body("body", 3.0, true)],
            |s| s.iter().any(|s| s.tracked),
        );
        assert!(got.iter().any(|s| s.tracked));
        drop(server);
        let t0 = Instant::now();
        let mut out = Vec::new();
        let err = loop {
            match client.poll(Duration::from_millis(20), &mut out) {
                Err(e) => break e,
                Ok(()) => assert!(t0.elapsed() < Duration::from_secs(1), "{mode:?}: no error"),
            }
        };
        assert!(matches!(err, ClientError::Io { .. }), "{mode:?}: {err:?}");
        assert!(
            t0.elapsed() < Duration::from_millis(500),
            "{mode:?}: {:?}",
            t0.elapsed()
        );

        let server = VrpnServer::bind(port, ["body"]).unwrap();
        assert_eq!(server.port(), port);
        let mut client = VrpnClient::connect(config(port, mode, &["body"])).unwrap();
        let got = pump(
            &server,
            &mut client,
            |_| vec![body("body", 4.0, true)],
            |s| s.iter().any(|s| s.tracked),
        );
        let want = body("body", 4.0, true);
        assert!(
            got.iter()
                .any(|s| s.tracked && s.position_m == want.position_m),
            "{mode:?}"
        );
    }
}

#[test]
fn no_server_is_a_bounded_connect_error() {
    let port = {
        let s = VrpnServer::bind(0, ["body"]).unwrap();
        s.port()
    };
    for mode in MODES {
        let mut cfg = config(port, mode, &["body"]);
        cfg.connect_timeout = Duration::from_millis(300);
        let t0 = Instant::now();
        assert!(VrpnClient::connect(cfg).is_err());
        assert!(t0.elapsed() < Duration::from_secs(1));
    }
}

#[test]
fn garbage_on_the_server_port_does_not_stop_it() {
    let server = VrpnServer::bind(0, ["body"]).unwrap();
    let junk = UdpSocket::bind("127.0.0.1:0").unwrap();
    for d in [
        &b"\xff\xfe\x00garbage"[..],
        b"127.0.0.1 80\0",
        b"a;b 5000\0",
        b"",
        &[0u8; 300],
    ] {
        junk.send_to(d, ("127.0.0.1", server.port())).unwrap();
    }
    {
        use std::io::Write;
        let mut s = std::net::TcpStream::connect(("127.0.0.1", server.port())).unwrap();
        s.write_all(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    }
    for mode in MODES {
        let mut client = VrpnClient::connect(config(server.port(), mode, &["body"])).unwrap();
        let got = pump(
            &server,
            &mut client,
            |_| vec![body("body", 5.0, true)],
            |s| s.iter().any(|s| s.tracked),
        );
        assert!(got.iter().any(|s| s.tracked), "{mode:?}");
    }
}
