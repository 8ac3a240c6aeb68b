//! The link wrapper over loopback UDP: URLs, exchange, peer learning,
//! garbage counting, signing and key files.

use std::io::Write;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use uam_mavlink_link::link::{Endpoint, parse_signing_key};
use uam_mavlink_link::messages::{COMPONENT_ONBOARD_COMPUTER, onboard_heartbeat, px4_heartbeat};
use uam_mavlink_link::{
    LinkConfig, LinkError, MavLink, MavMessage, Px4Mode, SigningSettings, load_signing_key,
};

const WAIT: Duration = Duration::from_secs(2);

fn server() -> MavLink {
    MavLink::open(&LinkConfig::new(
        "udpin:127.0.0.1:0",
        1,
        COMPONENT_ONBOARD_COMPUTER,
    ))
    .unwrap()
}

fn client_of(server: &MavLink, signing: Option<SigningSettings>) -> MavLink {
    let port = server.local_addr().unwrap().port();
    let mut cfg = LinkConfig::new(format!("udpout:127.0.0.1:{port}"), 1, 1);
    cfg.signing = signing;
    MavLink::open(&cfg).unwrap()
}

fn is_heartbeat(m: &Option<(uam_mavlink_link::MavHeader, MavMessage)>) -> bool {
    matches!(m, Some((_, MavMessage::HEARTBEAT(_))))
}

#[test]
fn urls_parse_or_fail_clearly() {
    assert!(
        matches!(Endpoint::parse("udpin:127.0.0.1:14540"), Ok(Endpoint::UdpIn(a)) if a.port() == 14540)
    );
    assert!(matches!(
        Endpoint::parse("udpout:localhost:14580"),
        Ok(Endpoint::UdpOut(_))
    ));
    assert!(matches!(
        Endpoint::parse("serial:/dev/ttyACM0:921600"),
        Ok(Endpoint::Serial { baud: 921_600, .. })
    ));
    for bad in [
        "tcp:1.2.3.4:5",
        "udpin:nonsense",
        "serial:/dev/ttyS0:fast",
        "serial::57600",
        "",
        "udpout",
    ] {
        assert!(
            matches!(Endpoint::parse(bad), Err(LinkError::InvalidUrl { .. })),
            "{bad}"
        );
    }
    assert!(MavLink::open(&LinkConfig::new("serial:/nonexistent/tty:57600", 1, 1)).is_err());
}

#[test]
fn exchange_both_ways_and_learn_the_peer() {
    let srv = server();
    let cli = client_of(&srv, None);
    // The server has no peer yet: its send is skipped and counted.
    assert_eq!(srv.send(&onboard_heartbeat()).unwrap(), 0);
    assert_eq!(srv.stats().tx_no_peer, 1);
    assert!(cli.send(&px4_heartbeat(Px4Mode::Offboard, true)).unwrap() > 0);
    let (h, m) = srv.recv_timeout(WAIT).unwrap().expect("a heartbeat");
    assert_eq!((h.system_id, h.component_id), (1, 1));
    assert!(matches!(m, MavMessage::HEARTBEAT(d) if d.custom_mode == 6 << 16));
    assert_eq!(
        srv.peer_addr(),
        cli.local_addr().map(|a| ([127, 0, 0, 1], a.port()).into())
    );
    assert!(srv.send(&onboard_heartbeat()).unwrap() > 0);
    let (h, _) = cli.recv_timeout(WAIT).unwrap().expect("reply");
    assert_eq!(h.component_id, COMPONENT_ONBOARD_COMPUTER);
    // Nothing more: try_recv and a short timeout both say None, promptly.
    let t0 = Instant::now();
    assert!(cli.try_recv().unwrap().is_none());
    assert!(
        cli.recv_timeout(Duration::from_millis(20))
            .unwrap()
            .is_none()
    );
    assert!(t0.elapsed() < Duration::from_secs(1));
}

#[test]
fn several_frames_in_one_datagram_are_all_delivered() {
    let srv = server();
    let port = srv.local_addr().unwrap().port();
    let mut datagram = Vec::new();
    for mode in [Px4Mode::Manual, Px4Mode::Position, Px4Mode::Offboard] {
        let header = uam_mavlink_link::MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        };
        uam_mavlink_link::mavlink::write_versioned_msg(
            &mut datagram,
            uam_mavlink_link::mavlink::MavlinkVersion::V2,
            header,
            &px4_heartbeat(mode, false),
        )
        .unwrap();
    }
    datagram.extend_from_slice(b"trailing junk");
    let raw = UdpSocket::bind("127.0.0.1:0").unwrap();
    raw.send_to(&datagram, ("127.0.0.1", port)).unwrap();
    let mut modes = Vec::new();
    for _ in 0..3 {
        if let Some((_, MavMessage::HEARTBEAT(d))) = srv.recv_timeout(WAIT).unwrap() {
            modes.push(Px4Mode::from_custom_mode(d.custom_mode));
        }
    }
    assert_eq!(
        modes,
        [Px4Mode::Manual, Px4Mode::Position, Px4Mode::Offboard]
    );
    assert_eq!(srv.stats().rx_garbage_datagrams, 0);
}

#[test]
fn garbage_is_counted_and_never_stops_the_link_nor_steals_the_peer() {
    let srv = server();
    let cli = client_of(&srv, None);
    cli.send(&onboard_heartbeat()).unwrap();
    assert!(is_heartbeat(&srv.recv_timeout(WAIT).unwrap()));
    let peer = srv.peer_addr();
    let port = srv.local_addr().unwrap().port();
    let attacker = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let n = 2_000;
    for i in 0..n {
        let len = rng.random_range(1..600);
        let mut d: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        if i % 3 == 0 {
            d[0] = 0xFD; // looks like a MAVLink 2 start
        }
        attacker.send_to(&d, ("127.0.0.1", port)).unwrap();
        if i % 50 == 0 {
            // Keep the socket buffer from overflowing; the receiver drains as it goes.
            while srv.try_recv().unwrap().is_some() {}
        }
    }
    cli.send(&onboard_heartbeat()).unwrap();
    let deadline = Instant::now() + WAIT;
    let mut got = false;
    while Instant::now() < deadline && !got {
        got = is_heartbeat(&srv.recv_timeout(Duration::from_millis(50)).unwrap());
    }
    assert!(
        got,
        "the valid frame after the garbage must come through: {:?}",
        srv.stats()
    );
    let s = srv.stats();
    assert!(s.rx_garbage_datagrams > 0 && s.rx_garbage_datagrams <= n);
    assert_eq!(s.rx_datagrams, s.rx_garbage_datagrams + 2);
    assert_eq!(srv.peer_addr(), peer, "garbage must not redirect replies");
}

fn signing(key: [u8; 32]) -> SigningSettings {
    SigningSettings::with_key(key, 0)
}

/// A file with mode 0600 holding `contents`.
fn private_file(path: &std::path::Path, contents: &[u8]) {
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .unwrap();
    f.write_all(contents).unwrap();
}

fn addr_of(link: &MavLink) -> Option<std::net::SocketAddr> {
    link.local_addr().map(|a| ([127, 0, 0, 1], a.port()).into())
}

#[test]
fn udpin_learns_its_peer_only_from_the_configured_ids() {
    let mut cfg = LinkConfig::new("udpin:127.0.0.1:0", 1, 191);
    cfg.peer_ids = Some((1, 1));
    let srv = MavLink::open(&cfg).unwrap();
    let port = srv.local_addr().unwrap().port();
    let other = MavLink::open(&LinkConfig::new(format!("udpout:127.0.0.1:{port}"), 99, 1)).unwrap();
    let autopilot = client_of(&srv, None);
    // Another system's heartbeat is delivered (the caller counts it) but
    // says nothing about where the autopilot is.
    other.send(&px4_heartbeat(Px4Mode::Offboard, true)).unwrap();
    let (h, _) = srv
        .recv_timeout(WAIT)
        .unwrap()
        .expect("the frame of system 99");
    assert_eq!(h.system_id, 99);
    assert_eq!(srv.peer_addr(), None, "system 99 must not become the peer");
    assert_eq!(srv.send(&onboard_heartbeat()).unwrap(), 0);
    autopilot
        .send(&px4_heartbeat(Px4Mode::Position, false))
        .unwrap();
    assert!(is_heartbeat(&srv.recv_timeout(WAIT).unwrap()));
    assert_eq!(srv.peer_addr(), addr_of(&autopilot));
    other.send(&px4_heartbeat(Px4Mode::Offboard, true)).unwrap();
    assert!(is_heartbeat(&srv.recv_timeout(WAIT).unwrap()));
    assert_eq!(
        srv.peer_addr(),
        addr_of(&autopilot),
        "a later frame of system 99 must not redirect the link"
    );
    srv.send(&onboard_heartbeat()).unwrap();
    assert!(is_heartbeat(&autopilot.recv_timeout(WAIT).unwrap()));
    assert!(
        other
            .recv_timeout(Duration::from_millis(100))
            .unwrap()
            .is_none(),
        "system 99 receives nothing"
    );
}

#[test]
fn unsigned_or_forged_frames_of_the_right_ids_never_become_the_peer() {
    let key = [0x42; 32];
    let mut cfg = LinkConfig::new("udpin:127.0.0.1:0", 1, 191);
    cfg.signing = Some(signing(key));
    cfg.peer_ids = Some((1, 1));
    let srv = MavLink::open(&cfg).unwrap();
    let unsigned = client_of(&srv, None);
    let forged = client_of(&srv, Some(signing([0x43; 32])));
    unsigned
        .send(&px4_heartbeat(Px4Mode::Offboard, true))
        .unwrap();
    forged
        .send(&px4_heartbeat(Px4Mode::Offboard, true))
        .unwrap();
    assert!(
        srv.recv_timeout(Duration::from_millis(200))
            .unwrap()
            .is_none()
    );
    assert_eq!(srv.peer_addr(), None);
    assert_eq!(srv.stats().rx_bad_signature, 2);
    assert_eq!(srv.stats().rx_garbage_datagrams, 0);
    let good = client_of(&srv, Some(signing(key)));
    good.send(&px4_heartbeat(Px4Mode::Offboard, true)).unwrap();
    assert!(is_heartbeat(&srv.recv_timeout(WAIT).unwrap()));
    assert_eq!(srv.peer_addr(), addr_of(&good));
}

#[test]
fn a_replayed_signed_frame_is_dropped() {
    let key = [0x77; 32];
    // Capture what a signing autopilot puts on the wire.
    let tap = UdpSocket::bind("127.0.0.1:0").unwrap();
    tap.set_read_timeout(Some(WAIT)).unwrap();
    let mut out = LinkConfig::new(
        format!("udpout:127.0.0.1:{}", tap.local_addr().unwrap().port()),
        1,
        1,
    );
    out.signing = Some(signing(key));
    let autopilot = MavLink::open(&out).unwrap();
    autopilot
        .send(&px4_heartbeat(Px4Mode::Offboard, true))
        .unwrap();
    let mut buf = [0u8; 300];
    let (n, _) = tap.recv_from(&mut buf).unwrap();
    let frame = &buf[..n];
    assert_eq!(frame[2] & 1, 1, "the frame is signed");
    let mut cfg = LinkConfig::new("udpin:127.0.0.1:0", 1, 191);
    cfg.signing = Some(signing(key));
    cfg.peer_ids = Some((1, 1));
    let srv = MavLink::open(&cfg).unwrap();
    let port = srv.local_addr().unwrap().port();
    let real = UdpSocket::bind("127.0.0.1:0").unwrap();
    real.send_to(frame, ("127.0.0.1", port)).unwrap();
    assert!(is_heartbeat(&srv.recv_timeout(WAIT).unwrap()));
    assert_eq!(srv.peer_addr(), real.local_addr().ok());
    // The same bytes again, from elsewhere: same stream, same timestamp.
    let attacker = UdpSocket::bind("127.0.0.1:0").unwrap();
    attacker.send_to(frame, ("127.0.0.1", port)).unwrap();
    assert!(
        srv.recv_timeout(Duration::from_millis(200))
            .unwrap()
            .is_none(),
        "a replay must be dropped"
    );
    let s = srv.stats();
    assert_eq!((s.rx_messages, s.rx_bad_signature), (1, 1));
    assert_eq!(
        srv.peer_addr(),
        real.local_addr().ok(),
        "a replay redirects nothing"
    );
    // A newer frame of the same stream still passes.
    autopilot
        .send(&px4_heartbeat(Px4Mode::Offboard, true))
        .unwrap();
    let (n, _) = tap.recv_from(&mut buf).unwrap();
    real.send_to(&buf[..n], ("127.0.0.1", port)).unwrap();
    assert!(is_heartbeat(&srv.recv_timeout(WAIT).unwrap()));
}

#[test]
fn allowlisted_messages_pass_unsigned_and_nothing_else() {
    let key = [0x21; 32];
    let mut s = signing(key);
    s.accept_unsigned_ids = vec![0]; // HEARTBEAT, as PX4
    let mut cfg = LinkConfig::new("udpin:127.0.0.1:0", 1, 1);
    cfg.signing = Some(s);
    let srv = MavLink::open(&cfg).unwrap();
    let unsigned = client_of(&srv, None);
    unsigned
        .send(&uam_mavlink_link::messages::velocity_setpoint(
            0,
            uam_mavlink_link::Target::default(),
            &uam_mavlink_link::VelocitySetpoint::ZERO,
        ))
        .unwrap();
    unsigned.send(&onboard_heartbeat()).unwrap();
    let (_, m) = srv.recv_timeout(WAIT).unwrap().expect("the heartbeat");
    assert!(matches!(m, MavMessage::HEARTBEAT(_)));
    assert!(
        srv.recv_timeout(Duration::from_millis(100))
            .unwrap()
            .is_none()
    );
    assert_eq!(srv.stats().rx_bad_signature, 1);
    // Signing switched off at run time (SETUP_SIGNING with a blank key): all passes.
    srv.set_signing(None);
    assert!(!srv.signing_active());
    unsigned
        .send(&uam_mavlink_link::messages::velocity_setpoint(
            0,
            uam_mavlink_link::Target::default(),
            &uam_mavlink_link::VelocitySetpoint::ZERO,
        ))
        .unwrap();
    assert!(srv.recv_timeout(WAIT).unwrap().is_some());
}

#[test]
fn an_allowlisted_unsigned_frame_is_delivered_but_never_redirects_the_link() {
    let key = [0x23; 32];
    let mut s = signing(key);
    s.accept_unsigned_ids = vec![0]; // HEARTBEAT, as PX4
    let mut cfg = LinkConfig::new("udpin:127.0.0.1:0", 1, 191);
    cfg.signing = Some(s);
    let srv = MavLink::open(&cfg).unwrap();
    let unsigned = client_of(&srv, None);
    let signed = client_of(&srv, Some(signing(key)));
    // Unsigned first: delivered, but the link has no peer yet.
    unsigned.send(&onboard_heartbeat()).unwrap();
    assert!(is_heartbeat(&srv.recv_timeout(WAIT).unwrap()));
    assert_eq!(srv.peer_addr(), None, "an unsigned frame set the peer");
    signed.send(&onboard_heartbeat()).unwrap();
    assert!(is_heartbeat(&srv.recv_timeout(WAIT).unwrap()));
    assert_eq!(srv.peer_addr(), addr_of(&signed));
    // A later unsigned heartbeat of the same ids leaves the replies where they were.
    unsigned.send(&onboard_heartbeat()).unwrap();
    assert!(is_heartbeat(&srv.recv_timeout(WAIT).unwrap()));
    assert_eq!(srv.peer_addr(), addr_of(&signed));
    assert_eq!(srv.stats().rx_bad_signature, 0);
}

#[test]
fn key_files_open_to_others_are_refused() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mavlink.key");
    private_file(&path, &[9; 32]);
    assert_eq!(load_signing_key(&path).unwrap(), [9; 32]);
    for mode in [0o640, 0o604, 0o660, 0o644, 0o610] {
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
        let e = load_signing_key(&path).unwrap_err();
        assert!(matches!(e, LinkError::KeyFileMode { .. }), "{mode:o}: {e}");
        let text = e.to_string();
        assert!(
            text.contains(&path.display().to_string()) && text.contains(&format!("{mode:04o}")),
            "{text}"
        );
    }
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o400)).unwrap();
    assert!(
        load_signing_key(&path).is_ok(),
        "0400 is stricter than 0600"
    );
}

#[test]
fn signed_links_accept_only_the_right_key() {
    let key = [0x5A; 32];
    let mut cfg = LinkConfig::new("udpin:127.0.0.1:0", 1, 191);
    cfg.signing = Some(signing(key));
    let srv = MavLink::open(&cfg).unwrap();
    let good = client_of(&srv, Some(signing(key)));
    let wrong = client_of(&srv, Some(signing([0x11; 32])));
    let unsigned = client_of(&srv, None);
    wrong.send(&onboard_heartbeat()).unwrap();
    unsigned.send(&onboard_heartbeat()).unwrap();
    good.send(&px4_heartbeat(Px4Mode::Offboard, false)).unwrap();
    let (_, m) = srv.recv_timeout(WAIT).unwrap().expect("the signed frame");
    assert!(matches!(m, MavMessage::HEARTBEAT(d) if d.custom_mode == 6 << 16));
    let s = srv.stats();
    assert_eq!(s.rx_bad_signature, 2);
    assert_eq!(s.rx_messages, 1);
    assert_eq!(
        srv.peer_addr(),
        good.local_addr().map(|a| ([127, 0, 0, 1], a.port()).into())
    );
    // The server's signed reply is accepted by the good client.
    srv.send(&onboard_heartbeat()).unwrap();
    assert!(is_heartbeat(&good.recv_timeout(WAIT).unwrap()));
}

#[test]
fn signing_key_files_raw_or_hex() {
    let key: [u8; 32] = std::array::from_fn(|i| i as u8 * 7);
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw.key");
    private_file(&raw, &key);
    assert_eq!(load_signing_key(&raw).unwrap(), key);
    let hex = dir.path().join("hex.key");
    let text: String = key.iter().map(|b| format!("{b:02X}")).collect();
    private_file(&hex, format!("  {text}\n").as_bytes());
    assert_eq!(load_signing_key(&hex).unwrap(), key);
    let s = SigningSettings::from_key_file(&hex, 3).unwrap();
    assert!(s.sign_outgoing && !s.allow_unsigned && s.link_id == 3);
    let shown = format!("{s:?}");
    assert!(
        shown.contains("<secret>") && !shown.contains("7, 14"),
        "{shown}"
    );
    assert!(matches!(
        parse_signing_key(&[1; 31]),
        Err(LinkError::SigningKey(_))
    ));
    assert!(matches!(
        parse_signing_key("zz".repeat(32).as_bytes()),
        Err(LinkError::SigningKey(_))
    ));
    assert!(matches!(
        load_signing_key(&dir.path().join("missing")),
        Err(LinkError::Io { .. })
    ));
}
