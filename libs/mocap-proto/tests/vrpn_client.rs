//! The VRPN client against a hand-scripted server on a localhost socket.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::time::{Duration, Instant};

use uam_mocap_proto::vrpn::codec::{
    POS_QUAT_TYPE, PosQuat, SENDER_DESCRIPTION, TYPE_DESCRIPTION, WireTime, encode_cookie,
    encode_message, encode_name_description,
};
use uam_mocap_proto::vrpn::{VrpnClient, VrpnConfig};
use uam_mocap_proto::{ClientError, MocapClient};

/// Accepts one client, exchanges cookies, describes sender 3 = "body" and
/// type 5 = Pos_Quat, then writes `after`.
fn scripted(after: Vec<u8>) -> (u16, std::thread::JoinHandle<()>) {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    let h = std::thread::spawn(move || {
        let (mut s, _): (TcpStream, _) = l.accept().unwrap();
        let mut cookie = [0u8; 24];
        s.write_all(&encode_cookie(0)).unwrap();
        s.read_exact(&mut cookie).unwrap();
        let t = WireTime::default();
        let mut out = Vec::new();
        encode_name_description(&mut out, SENDER_DESCRIPTION, 3, "body", t, 0).unwrap();
        encode_name_description(&mut out, TYPE_DESCRIPTION, 5, POS_QUAT_TYPE, t, 1).unwrap();
        s.write_all(&out).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        s.write_all(&after).unwrap();
        // Keep the connection open until the client is done.
        let mut sink = [0u8; 256];
        s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        while matches!(s.read(&mut sink), Ok(n) if n > 0) {}
    });
    (port, h)
}

fn report(sensor: i32, x: f64) -> Vec<u8> {
    let r = PosQuat {
        sensor,
        position: [x, 0.0, 0.0],
        quat_xyzw: [0.0, 0.0, 0.0, 1.0],
    };
    let mut out = Vec::new();
    encode_message(&mut out, WireTime::default(), 3, 5, 9, &r.encode()).unwrap();
    out
}

#[test]
fn sensor_choice_bad_payload_counted_and_lost_framing_ends_the_connection() {
    let mut after = report(1, 1.5);
    after.extend(report(0, 2.5));
    // A Pos_Quat of 56 bytes: counted and dropped.
    encode_message(&mut after, WireTime::default(), 3, 5, 10, &[0u8; 56]).unwrap();
    after.extend(report(1, 3.5));
    // A header whose length is out of bounds: the stream's framing is lost.
    let mut bad = report(1, 4.5);
    bad[..4].copy_from_slice(&0x00ff_ffffu32.to_be_bytes());
    after.extend(bad);
    let (port, server) = scripted(after);
    let mut cfg = VrpnConfig::new("127.0.0.1", ["body"]);
    cfg.port = port;
    cfg.sensor = 1;
    cfg.untracked_after = Duration::from_secs(10);
    let mut client = VrpnClient::connect(cfg).unwrap();
    let mut out = Vec::new();
    let end = Instant::now() + Duration::from_secs(2);
    let err = loop {
        match client.poll(Duration::from_millis(20), &mut out) {
            Err(e) => break e,
            Ok(()) => assert!(Instant::now() < end, "no error"),
        }
    };
    assert!(matches!(err, ClientError::Protocol(_)), "{err:?}");
    let xs: Vec<f64> = out.iter().map(|s| s.position_m[0]).collect();
    assert_eq!(xs, vec![1.5, 3.5]);
    let st = client.stats();
    assert_eq!(st.frames, 2);
    assert_eq!(st.decode_errors, 2);
    drop(client);
    server.join().unwrap();
}

#[test]
fn a_server_that_never_sends_its_cookie_is_a_bounded_error() {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    let h = std::thread::spawn(move || {
        let (s, _) = l.accept().unwrap();
        std::thread::sleep(Duration::from_millis(600));
        drop(s);
    });
    let mut cfg = VrpnConfig::new("127.0.0.1", ["body"]);
    cfg.port = port;
    cfg.connect_timeout = Duration::from_millis(300);
    let t0 = Instant::now();
    let r = VrpnClient::connect(cfg);
    assert!(matches!(r, Err(ClientError::Silent { .. })), "{r:?}");
    assert!(t0.elapsed() < Duration::from_millis(550));
    h.join().unwrap();
}

#[test]
fn a_non_vrpn_peer_is_a_protocol_error() {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    let h = std::thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        s.write_all(b"SSH-2.0-OpenSSH_9.6 Ubuntu-3ubuntu13\r\n")
            .unwrap();
        std::thread::sleep(Duration::from_millis(200));
    });
    let mut cfg = VrpnConfig::new("127.0.0.1", ["body"]);
    cfg.port = port;
    let r = VrpnClient::connect(cfg);
    assert!(matches!(r, Err(ClientError::Protocol(_))), "{r:?}");
    h.join().unwrap();
}
