//! The real bridge binary when its device goes away, and what it tells the
//! ground station about the stack: a TELEM2 serial adapter (a pty here)
//! unplugged and plugged back is reopened; one gone for good ends the bridge
//! with a non-zero status; the companion's HEARTBEAT turns CRITICAL and a
//! STATUSTEXT goes out when a stack service is down or in Error.

mod common;

use std::fs::File;
use std::io::Read;
use std::os::fd::AsFd;
use std::path::Path;
use std::time::{Duration, Instant};

use common::*;
use uam_mavlink_link::mavlink::dialects::common::{MavSeverity, MavState};
use uam_mavlink_link::{LinkConfig, MavLink, MavMessage};
use uam_msgs::{Health, ServiceState, topics};
use uam_runtime::Ipc;

const BRIDGE: &str = env!("CARGO_BIN_EXE_uam-mavlink-bridge");

/// A pty whose slave is reachable as `link`, like a udev-named adapter.
fn plug(link: &Path) -> (File, std::os::fd::OwnedFd) {
    let pty = uam_test_support::Pty::open().unwrap();
    pty.link_as(link).unwrap();
    (pty.master, pty.slave)
}

/// Reads what the bridge writes to the master for up to `d`; true once a
/// HEARTBEAT of the companion (MAVLink 2, system 1, component 191) is seen.
fn heartbeat_within(master: &mut File, d: Duration) -> bool {
    use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
    let start = Instant::now();
    let mut buf = Vec::new();
    while start.elapsed() < d {
        let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
        if poll(&mut fds, PollTimeout::from(50u16)).unwrap_or(0) == 0 {
            continue;
        }
        let mut chunk = [0u8; 512];
        match master.read(&mut chunk) {
            Ok(n) if n > 0 => buf.extend_from_slice(&chunk[..n]),
            _ => std::thread::sleep(Duration::from_millis(10)),
        }
        if buf
            .windows(10)
            .any(|w| w[0] == 0xFD && w[5] == 1 && w[6] == 191 && w[7..10] == [0, 0, 0])
        {
            return true;
        }
    }
    false
}

#[test]
fn an_unplugged_serial_adapter_is_reopened_and_one_gone_for_good_ends_the_bridge() {
    let dir = tempfile::tempdir().unwrap();
    let dev = dir.path().join("telem2");
    let (mut master, slave) = plug(&dev);
    let prefix = unique_prefix("serial");
    let ipc = Ipc::new("test-serial", &prefix).unwrap();
    let health = ipc.subscriber(&topics::health("mavlink-bridge")).unwrap();
    let url = format!("mavlink.url=serial:{}:921600", dev.display());
    let mut bridge = spawn_bridge(
        BRIDGE,
        &prefix,
        1,
        &["--set", &url, "--set", "mavlink.link_timeout_ms=2000"],
    );
    assert!(
        heartbeat_within(&mut master, Duration::from_secs(5)),
        "no heartbeat on the pty"
    );
    // Unplugged: the pty goes away and, as udev does for the adapter's
    // /dev/uam-telem2, so does the name.
    drop(master);
    drop(slave);
    std::fs::remove_file(&dev).unwrap();
    let mut last = String::new();
    let down = wait_for(Duration::from_secs(3), || {
        while let Some(h) = health.receive() {
            last = h.msg.detail.as_str().to_string();
            if h.msg.state == ServiceState::Error as u64 && last.starts_with("link-down") {
                return Some(());
            }
        }
        None
    });
    assert!(down.is_some(), "health never said link-down: {last:?}");
    // Plugged back (a new pty under the same name): reopened, heartbeats again.
    let (mut master, _slave) = plug(&dev);
    assert!(
        heartbeat_within(&mut master, Duration::from_secs(5)),
        "not reopened"
    );
    let reopened = wait_for(Duration::from_secs(2), || {
        while let Some(h) = health.receive() {
            last = h.msg.detail.as_str().to_string();
            if last.contains("reopens=1") && !last.starts_with("link-down") {
                return Some(());
            }
        }
        None
    });
    assert!(reopened.is_some(), "{last:?}");
    assert!(bridge.alive());
    // Gone for good: exit non-zero after mavlink.link_timeout_ms (2 s).
    drop(master);
    drop(_slave);
    std::fs::remove_file(&dev).unwrap();
    let gone = Instant::now();
    let status = wait_for(Duration::from_secs(8), || {
        bridge.try_status().ok().flatten()
    })
    .expect("the bridge did not exit");
    let after = gone.elapsed();
    assert!(!status.success(), "{status:?}");
    assert!(
        after >= Duration::from_millis(1_900) && after < Duration::from_secs(6),
        "exited after {after:?}"
    );
}

fn publish_health(p: &mut uam_runtime::Publisher<Health>, state: ServiceState) {
    let h = Health {
        state: state as u64,
        ..Default::default()
    };
    let _ = p.publish(h);
}

#[test]
fn the_companion_heartbeat_turns_critical_and_a_statustext_tells_each_change() {
    let gcs = MavLink::open(&LinkConfig::new("udpin:127.0.0.1:0", 255, 190)).unwrap();
    let port = gcs.local_addr().unwrap().port();
    let prefix = unique_prefix("stackhealth");
    let ipc = Ipc::new("test-stack", &prefix).unwrap();
    let mut pubs: Vec<_> = ["estimator", "planner", "arm-driver"]
        .iter()
        .map(|s| ipc.publisher(&topics::health(s)).unwrap())
        .collect();
    let _bridge = spawn_bridge(
        BRIDGE,
        &prefix,
        port,
        &["--set", "timeouts.service_health_ms=500"],
    );
    // What the bridge sends, with the services in `states` (None: silent).
    let mut watch = |states: [Option<ServiceState>; 3], want: MavState, text: &str| {
        let start = Instant::now();
        let (mut status, mut texts) = (None, Vec::new());
        let mut next = Instant::now();
        while start.elapsed() < Duration::from_secs(6) {
            if Instant::now() >= next {
                for (p, s) in pubs.iter_mut().zip(states) {
                    if let Some(s) = s {
                        publish_health(p, s);
                    }
                }
                next += Duration::from_millis(100);
            }
            match gcs.recv_timeout(Duration::from_millis(10)) {
                Ok(Some((h, MavMessage::HEARTBEAT(hb)))) if h.component_id == 191 => {
                    status = Some(hb.system_status);
                }
                Ok(Some((_, MavMessage::STATUSTEXT(t)))) => {
                    let s = t
                        .text
                        .to_str()
                        .unwrap_or("")
                        .trim_end_matches('\0')
                        .to_string();
                    texts.push((t.severity, s));
                }
                _ => {}
            }
            if status == Some(want) && texts.iter().any(|(_, s)| s == text) {
                return texts;
            }
        }
        panic!("wanted {want:?} and {text:?}; got {status:?} {texts:?}");
    };
    let t = watch(
        [None; 3],
        MavState::MAV_STATE_CRITICAL,
        "uam: estimator down, planner down, arm-driver down",
    );
    assert!(
        t.iter()
            .any(|(s, _)| *s == MavSeverity::MAV_SEVERITY_CRITICAL)
    );
    let ok = Some(ServiceState::Ok);
    watch([ok; 3], MavState::MAV_STATE_ACTIVE, "uam stack ok");
    watch(
        [ok, Some(ServiceState::Error), ok],
        MavState::MAV_STATE_CRITICAL,
        "uam: planner error",
    );
    watch(
        [ok, ok, None],
        MavState::MAV_STATE_CRITICAL,
        "uam: arm-driver down",
    );
}
