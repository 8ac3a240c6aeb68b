//! `uam launch` against emulated hardware: it starts the vehicle's whole set
//! (recorder, mocap client, estimator, planner, arm driver, MAVLink bridge),
//! an external `kill -TERM` of the planner is followed by a restart after
//! `RestartSec=` (`Restart=always`), and a service killed past its start
//! limit is reported as failed for good while the others go on, as systemd
//! does with `uam.target`.
//!
//! The arm driver gets emulated Dynamixel servos on a pseudo-terminal, the
//! bridge a UDP port of this test, `uam-mocap` a VRPN address where no
//! server answers yet (it connects in the background), the recorder a
//! temporary folder.

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use std::collections::BTreeMap;
use std::io::BufRead;
use std::net::UdpSocket;
use std::process::{Command, Stdio};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};
use uam_servo_emu::{DynamixelEmuConfig, EmulatedDynamixelBus};
use uam_system_tests::procs::{ChildGuard, SERVICES, find_bin, unique_prefix};

/// Waits up to `timeout` for a line containing `needle`; returns it, and
/// keeps every line read in `seen`.
fn line_with(
    lines: &Receiver<String>,
    needle: &str,
    timeout: Duration,
    seen: &mut Vec<String>,
) -> String {
    let start = Instant::now();
    while let Some(left) = timeout.checked_sub(start.elapsed()) {
        match lines.recv_timeout(left) {
            Ok(l) => {
                seen.push(l.clone());
                if l.contains(needle) {
                    return l;
                }
            }
            Err(_) => break,
        }
    }
    panic!(
        "no line with `{needle}` within {timeout:?}:\n{}",
        seen.join("\n")
    );
}

/// `uam-x (pid N)` pairs of the ready line.
fn pids(ready: &str) -> BTreeMap<String, u32> {
    ready
        .split(", ")
        .filter_map(|part| {
            let part = part.rsplit(": ").next()?;
            let (name, rest) = part.trim().split_once(" (pid ")?;
            let pid = rest.split(')').next()?.parse().ok()?;
            Some((name.to_string(), pid))
        })
        .collect()
}

fn alive(pid: u32) -> bool {
    // A zombie has exited (state Z); a live process is anything else.
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| s.rsplit_once(") ").map(|(_, r)| !r.starts_with('Z')))
        .unwrap_or(false)
}

#[test]
fn uam_launch_starts_the_whole_set_restarts_a_sigterm_and_reports_a_unit_given_up_on() {
    let uam = find_bin("uam").unwrap_or_else(|e| panic!("{e}"));
    let tmp = tempfile::tempdir().unwrap();
    let bus = EmulatedDynamixelBus::spawn(DynamixelEmuConfig::default()).unwrap();
    let autopilot = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mocap_port = {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.local_addr().unwrap().port()
    };
    let key = tmp.path().join("mavlink.key");
    {
        use std::io::Write;
        use std::os::unix::fs::OpenOptionsExt;
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(&key)
            .unwrap();
        f.write_all(&[7u8; 32]).unwrap();
    }
    let recordings = tmp.path().join("recordings");
    std::fs::create_dir_all(&recordings).unwrap();
    let sets = [
        format!("arm.bus.device={}", bus.device_path()),
        format!(
            "mavlink.url=udpout:127.0.0.1:{}",
            autopilot.local_addr().unwrap().port()
        ),
        format!("mavlink.signing_key_file={}", key.display()),
        "mocap.kind=vrpn".to_string(),
        "mocap.host=127.0.0.1".to_string(),
        format!("mocap.port={mocap_port}"),
        "mocap.body=uam".to_string(),
        "mocap.target=target".to_string(),
        format!("recorder.dir={}", recordings.display()),
    ];
    let mut cmd = Command::new(&uam);
    cmd.arg("launch")
        .args(["--ipc-prefix", &unique_prefix("launch")])
        .arg("--logs")
        .arg(tmp.path().join("logs"));
    for s in &sets {
        cmd.args(["--set", s]);
    }
    let mut child = ChildGuard::spawn(
        cmd.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
    )
    .expect("start uam launch");
    let stdout = child.child_mut().stdout.take().expect("piped stdout");
    let (tx, lines) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    let mut seen = Vec::new();
    let ready = line_with(
        &lines,
        " ready (IPC prefix",
        Duration::from_secs(60),
        &mut seen,
    );
    let started = pids(&ready);
    // All six, each a live process.
    let names: Vec<&str> = started.keys().map(String::as_str).collect();
    let mut want = SERVICES.to_vec();
    want.sort_unstable();
    assert_eq!(names, want, "{ready}");
    for (n, &pid) in &started {
        assert!(alive(pid), "{n} (pid {pid}) is not running");
    }

    // An external SIGTERM: a clean exit, restarted after RestartSec.
    let planner = started["uam-planner"];
    kill(Pid::from_raw(planner as i32), Signal::SIGTERM).unwrap();
    let t = Instant::now();
    let l = line_with(&lines, "uam-planner ", Duration::from_secs(10), &mut seen);
    assert!(
        l.contains("exited with status 0; restarting in 500 ms")
            || l.contains("was killed by signal SIGTERM; restarting in 500 ms"),
        "{l}"
    );
    line_with(
        &lines,
        "uam-planner ready again",
        Duration::from_secs(10),
        &mut seen,
    );
    assert!(
        t.elapsed() >= Duration::from_millis(500),
        "{:?}",
        t.elapsed()
    );
    assert!(!alive(planner));

    // uam-mocap killed again and again: the sixth start would pass its start
    // limit (5 starts in 60 s), so it is given up on and reported; the
    // others are not touched.
    for _ in 0..5 {
        let pid = std::fs::read_dir("/proc")
            .unwrap()
            .flatten()
            .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
            .find(|&p| {
                let stat = std::fs::read_to_string(format!("/proc/{p}/stat")).unwrap_or_default();
                let ppid = stat
                    .rsplit_once(") ")
                    .and_then(|(_, r)| r.split(' ').nth(1)?.parse::<u32>().ok());
                ppid == Some(child.child_mut().id())
                    && stat.contains("(uam-mocap)")
                    && !stat.contains(") Z")
            })
            .expect("a running uam-mocap under uam launch");
        kill(Pid::from_raw(pid as i32), Signal::SIGKILL).unwrap();
        let l = line_with(&lines, "uam-mocap", Duration::from_secs(10), &mut seen);
        if l.contains("failed for good") {
            break;
        }
        line_with(
            &lines,
            "uam-mocap ready again",
            Duration::from_secs(10),
            &mut seen,
        );
    }
    assert!(
        seen.iter().any(|l| l.contains(
            "uam-mocap.service failed for good: was killed by signal SIGKILL; start limit hit (5 starts within 60 s)"
        )),
        "{}",
        seen.join("\n")
    );
    for (n, &pid) in &started {
        if n != "uam-planner" && n != "uam-mocap" {
            assert!(alive(pid), "{n} (pid {pid}) stopped with uam-mocap");
        }
    }

    // Ctrl-C (SIGINT) stops the rest cleanly; the launch reports the unit
    // it gave up on and exits 0.
    kill(Pid::from_raw(child.child_mut().id() as i32), Signal::SIGINT).unwrap();
    let st = child
        .wait_timeout(Duration::from_secs(20))
        .unwrap()
        .expect("uam launch stops on SIGINT");
    let rest: Vec<String> = lines.try_iter().collect();
    seen.extend(rest);
    assert_eq!(st.code(), Some(0), "{}", seen.join("\n"));
    assert!(
        seen.iter()
            .any(|l| l.contains("uam launch: failed for good: uam-mocap")),
        "{}",
        seen.join("\n")
    );
    for (n, &pid) in &started {
        assert!(!alive(pid), "{n} (pid {pid}) still running after the stop");
    }
}
