//! sd_notify as systemd speaks it: READY=1, WATCHDOG=1 at half of
//! WATCHDOG_USEC, STOPPING=1 and exit status 0 on SIGTERM.

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};
use uam_msgs::NodeId;
use uam_runtime::{CommonArgs, Flow, Runtime};
use uam_test_support::{spawn_test_child, unique_prefix};

fn service_main() {
    let args = CommonArgs {
        ipc_prefix: std::env::var("UAM_IPC_PREFIX").unwrap(),
        ..Default::default()
    };
    let airframe = uam_config::Airframe::paper();
    let mut rt = Runtime::new("notify-test", NodeId::Tool, &args, &airframe).unwrap();
    rt.spin(|_, _| Flow::Continue).unwrap();
}

#[test]
fn child_entry() {
    if std::env::var("UAM_TEST_CHILD").as_deref() == Ok("service") {
        service_main();
    }
}

fn recv(sock: &UnixDatagram) -> Option<String> {
    let mut buf = [0u8; 512];
    match sock.recv(&mut buf) {
        Ok(n) => Some(String::from_utf8_lossy(&buf[..n]).into_owned()),
        Err(_) => None,
    }
}

#[test]
fn ready_watchdog_stopping_and_clean_exit_on_sigterm() {
    let dir = std::env::temp_dir().join(format!("uam-notify-{}", unique_prefix("n")));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("notify.sock");
    let sock = UnixDatagram::bind(&path).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let start = Instant::now();
    let mut child = spawn_test_child(
        "child_entry",
        "service",
        &unique_prefix("notify"),
        &[
            ("NOTIFY_SOCKET", path.to_str().unwrap()),
            ("WATCHDOG_USEC", "200000"),
        ],
    )
    .expect("spawn child");
    let mut ready_at = None;
    while start.elapsed() < Duration::from_secs(5) && ready_at.is_none() {
        if recv(&sock).is_some_and(|m| m.lines().any(|l| l == "READY=1")) {
            ready_at = Some(start.elapsed());
        }
    }
    let ready_at = ready_at.expect("no READY=1");
    assert!(
        ready_at < Duration::from_secs(2),
        "READY=1 after {ready_at:?}"
    );

    // WATCHDOG_USEC = 200 ms: pings every 100 ms, so about 10 in one second.
    let t0 = Instant::now();
    let mut pings = 0;
    while t0.elapsed() < Duration::from_secs(1) {
        if recv(&sock).is_some_and(|m| m.lines().any(|l| l == "WATCHDOG=1")) {
            pings += 1;
        }
    }
    assert!(
        (6..=14).contains(&pings),
        "{pings} watchdog pings in 1 s, expected about 10"
    );

    kill(Pid::from_raw(child.id() as i32), Signal::SIGTERM).unwrap();
    let mut stopping = false;
    let t1 = Instant::now();
    while t1.elapsed() < Duration::from_secs(5) && !stopping {
        stopping = recv(&sock).is_some_and(|m| m.lines().any(|l| l == "STOPPING=1"));
    }
    assert!(stopping, "no STOPPING=1 after SIGTERM");
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "{status:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
