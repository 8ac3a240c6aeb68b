//! The `serial:` transport on a pseudo-terminal: frames both ways, garbage skipped.

use std::io::Write;
use std::sync::mpsc;
use std::time::Duration;

use uam_mavlink_link::mavlink::{MavlinkReader, MavlinkVersion, write_versioned_msg};
use uam_mavlink_link::messages::{onboard_heartbeat, px4_heartbeat};
use uam_mavlink_link::{LinkConfig, MavHeader, MavLink, MavMessage, Px4Mode};

#[test]
fn frames_cross_a_pty_in_both_directions() {
    let pty = uam_test_support::Pty::open().unwrap();
    let path = pty.path.clone();
    let link = MavLink::open(&LinkConfig::new(
        format!("serial:{}:115200", path.display()),
        1,
        191,
    ))
    .unwrap();
    assert_eq!(link.local_addr(), None);
    let mut master = pty.master;

    let mut bytes = b"\xFD\x09 line noise \xFE\x01".to_vec();
    let header = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 9,
    };
    write_versioned_msg(
        &mut bytes,
        MavlinkVersion::V2,
        header,
        &px4_heartbeat(Px4Mode::Position, true),
    )
    .unwrap();
    master.write_all(&bytes).unwrap();
    let (h, m) = link
        .recv_timeout(Duration::from_secs(2))
        .unwrap()
        .expect("the heartbeat after the noise");
    assert_eq!((h.system_id, h.component_id, h.sequence), (1, 1, 9));
    assert!(matches!(m, MavMessage::HEARTBEAT(d) if d.custom_mode == 3 << 16));
    assert!(
        link.recv_timeout(Duration::from_millis(20))
            .unwrap()
            .is_none()
    );

    assert!(link.send(&onboard_heartbeat()).unwrap() > 0);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut reader = MavlinkReader::new(master);
        let _ = tx.send(
            reader
                .read_any_message::<MavMessage>()
                .map(|(h, _)| h.component_id)
                .ok(),
        );
    });
    assert_eq!(rx.recv_timeout(Duration::from_secs(2)).unwrap(), Some(191));
    assert_eq!(link.stats().tx_messages, 1);
    drop(pty.slave);
}
