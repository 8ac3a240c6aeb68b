//! Every service binary run as systemd runs it (`Type=notify`, `WatchdogSec=`):
//! `NOTIFY_SOCKET` and `WATCHDOG_USEC` set, `READY=1` within 2 s, `WATCHDOG=1`
//! at half of `WATCHDOG_USEC`, no ping while the process hangs (SIGSTOP),
//! pings again after SIGCONT, and `STOPPING=1` and exit status 0 on SIGTERM.
//!
//! The drivers start without hardware: the arm driver gets emulated Dynamixel
//! servos on a pseudo-terminal as its bus, the MAVLink bridge a UDP port of
//! this test.

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use std::fs::File;
use std::net::UdpSocket;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use uam_servo_emu::{DynamixelEmuConfig, EmulatedDynamixelBus};
use uam_system_tests::procs::{ChildGuard, find_bin, repo_root, unique_prefix, wait_for};

/// WATCHDOG_USEC the test sets: pings every 150 ms.
const WATCHDOG_USEC: u64 = 300_000;
const PING: Duration = Duration::from_micros(WATCHDOG_USEC / 2);

/// What a service needs in place of its hardware; dropped after the child.
#[derive(Default)]
struct Hardware {
    /// The servo bus on a pty whose slave the driver opens.
    _servos: Option<EmulatedDynamixelBus>,
    /// The autopilot's UDP port the bridge sends to.
    _udp: Option<UdpSocket>,
    /// The folder of the bridge's signing key.
    _key_dir: Option<tempfile::TempDir>,
}

fn hardware_for(service: &str) -> (Vec<String>, Hardware) {
    match service {
        "uam-arm-driver" => {
            // Dynamixel X servos (ids 1..=4, as the airframe's joints)
            // answering on a pseudo-terminal.
            let bus = EmulatedDynamixelBus::spawn(DynamixelEmuConfig::default()).unwrap();
            (
                vec![
                    "--set".into(),
                    format!("arm.bus.device={}", bus.device_path()),
                ],
                Hardware {
                    _servos: Some(bus),
                    ..Default::default()
                },
            )
        }
        "uam-mavlink-bridge" => {
            let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
            let port = sock.local_addr().unwrap().port();
            let dir = tempfile::tempdir().unwrap();
            let (key, _) = uam_test_support::signing_key_file(dir.path(), "mavlink.key");
            (
                vec![
                    "--set".into(),
                    format!("mavlink.url=udpout:127.0.0.1:{port}"),
                    "--set".into(),
                    format!("mavlink.signing_key_file={}", key.display()),
                ],
                Hardware {
                    _udp: Some(sock),
                    _key_dir: Some(dir),
                    ..Default::default()
                },
            )
        }
        _ => (Vec::new(), Hardware::default()),
    }
}

/// The notification socket systemd would hold, and the messages on it.
struct Notify {
    sock: UnixDatagram,
    path: PathBuf,
}

impl Notify {
    fn bind(dir: &Path) -> Self {
        let path = dir.join("notify.sock");
        let sock = UnixDatagram::bind(&path).unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(20)))
            .unwrap();
        Notify { sock, path }
    }

    /// The lines of the next datagram, if one comes within 20 ms.
    fn recv(&self) -> Option<Vec<String>> {
        let mut buf = [0u8; 4096];
        let n = self.sock.recv(&mut buf).ok()?;
        Some(
            String::from_utf8_lossy(&buf[..n])
                .lines()
                .map(str::to_string)
                .collect(),
        )
    }

    /// Waits up to `timeout` for a datagram with the line `line`.
    fn wait_line(&self, line: &str, timeout: Duration) -> Option<Duration> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if self.recv().is_some_and(|m| m.iter().any(|l| l == line)) {
                return Some(start.elapsed());
            }
        }
        None
    }

    /// The times of `WATCHDOG=1` messages during `window`.
    fn pings(&self, window: Duration) -> Vec<Instant> {
        let start = Instant::now();
        let mut at = Vec::new();
        while start.elapsed() < window {
            if self
                .recv()
                .is_some_and(|m| m.iter().any(|l| l == "WATCHDOG=1"))
            {
                at.push(Instant::now());
            }
        }
        at
    }

    /// Throws away whatever is queued.
    fn drain(&self) {
        self.sock.set_nonblocking(true).unwrap();
        let mut buf = [0u8; 4096];
        while self.sock.recv(&mut buf).is_ok() {}
        self.sock.set_nonblocking(false).unwrap();
    }
}

/// The process state letter from /proc (`T` when stopped).
fn proc_state(pid: u32) -> Option<char> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    stat.rsplit_once(") ")?.1.chars().next()
}

fn run_as_systemd_would(service: &str) {
    let exe = find_bin(service).unwrap_or_else(|e| panic!("{e}"));
    let dir = tempfile::tempdir().unwrap();
    let notify = Notify::bind(dir.path());
    let (extra, hardware) = hardware_for(service);
    let log_path = dir.path().join("stderr.log");
    let log = File::create(&log_path).unwrap();
    let log_text = || std::fs::read_to_string(&log_path).unwrap_or_default();
    let airframe = repo_root().join("hardware-config/airframes/paper-uam.toml");

    let start = Instant::now();
    let mut child = ChildGuard::spawn(
        Command::new(&exe)
            .arg("--ipc-prefix")
            .arg(unique_prefix(service.trim_start_matches("uam-")))
            .args(&extra)
            .env("UAM_AIRFRAME", &airframe)
            .env("NOTIFY_SOCKET", &notify.path)
            .env("WATCHDOG_USEC", WATCHDOG_USEC.to_string())
            .env_remove("WATCHDOG_PID")
            .env_remove("UAM_IPC_PREFIX")
            .env_remove("UAM_CLOCK")
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log),
    )
    .unwrap();
    let pid = Pid::from_raw(child.id() as i32);

    // READY=1 within 2 s of the start.
    let ready = notify.wait_line(
        "READY=1",
        Duration::from_secs(2).saturating_sub(start.elapsed()),
    );
    assert!(
        ready.is_some(),
        "{service}: no READY=1 within 2 s (exit status {:?}); its log:\n{}",
        child.try_status().unwrap(),
        log_text()
    );

    // WATCHDOG=1 every WATCHDOG_USEC / 2 = 150 ms: about 10 in 1.5 s.
    let pings = notify.pings(Duration::from_millis(1500));
    let gaps: Vec<Duration> = pings.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(
        (7..=13).contains(&pings.len()),
        "{service}: {} WATCHDOG=1 in 1.5 s, expected about 10 (gaps {gaps:?}); log:\n{}",
        pings.len(),
        log_text()
    );
    let mean = gaps.iter().sum::<Duration>() / gaps.len().max(1) as u32;
    assert!(
        mean > PING * 7 / 10 && mean < PING * 13 / 10,
        "{service}: mean ping interval {mean:?}, expected {PING:?}"
    );
    // Never late enough for systemd (WatchdogSec = 2 intervals) to kill it.
    let worst = gaps.iter().max().copied().unwrap_or_default();
    assert!(
        worst < PING * 2,
        "{service}: a gap of {worst:?} between pings"
    );

    // A hung process sends nothing.
    kill(pid, Signal::SIGSTOP).unwrap();
    assert!(
        wait_for(Duration::from_secs(2), || (proc_state(child.id())
            == Some('T'))
        .then_some(()))
        .is_some(),
        "{service} did not stop"
    );
    notify.drain();
    let while_stopped = notify.pings(PING * 5);
    assert!(
        while_stopped.is_empty(),
        "{service}: {} WATCHDOG=1 while stopped",
        while_stopped.len()
    );
    kill(pid, Signal::SIGCONT).unwrap();
    assert!(
        notify.wait_line("WATCHDOG=1", PING * 4).is_some(),
        "{service}: no WATCHDOG=1 after SIGCONT"
    );

    // SIGTERM: STOPPING=1, then exit status 0.
    kill(pid, Signal::SIGTERM).unwrap();
    assert!(
        notify
            .wait_line("STOPPING=1", Duration::from_secs(5))
            .is_some(),
        "{service}: no STOPPING=1 after SIGTERM; log:\n{}",
        log_text()
    );
    let status = child.wait_timeout(Duration::from_secs(5)).unwrap();
    assert!(
        status.is_some_and(|s| s.code() == Some(0)),
        "{service}: exit status {status:?} after SIGTERM, expected 0; log:\n{}",
        log_text()
    );
    drop(hardware);
}

#[test]
fn estimator_speaks_sd_notify() {
    run_as_systemd_would("uam-estimator");
}

#[test]
fn planner_speaks_sd_notify() {
    run_as_systemd_would("uam-planner");
}

#[test]
fn arm_driver_speaks_sd_notify() {
    run_as_systemd_would("uam-arm-driver");
}

#[test]
fn mavlink_bridge_speaks_sd_notify() {
    run_as_systemd_would("uam-mavlink-bridge");
}
