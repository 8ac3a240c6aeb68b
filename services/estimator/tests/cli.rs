//! The estimator binary's command line: the shared options, and a bad
//! override refused at start with the key named.

use std::process::Command;

use uam_test_support::{ChildGuard, unique_prefix};

#[test]
fn help_lists_the_common_options() {
    let out = Command::new(env!("CARGO_BIN_EXE_uam-estimator"))
        .arg("--help")
        .output()
        .expect("run uam-estimator");
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    for opt in ["--airframe", "--ipc-prefix", "--clock", "--set"] {
        assert!(text.contains(opt), "--help lacks {opt}:\n{text}");
    }
}

#[test]
fn an_invalid_override_is_refused_naming_the_key() {
    let out = Command::new(env!("CARGO_BIN_EXE_uam-estimator"))
        .args(["--ipc-prefix", &unique_prefix("est-cli")])
        .args(["--set", "estimator.gate_m=-1"])
        .output()
        .expect("run uam-estimator");
    assert!(!out.status.success(), "accepted a negative gate: {out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("estimator.gate_m"),
        "error does not name the key: {err}"
    );
}

fn start(prefix: &str) -> ChildGuard {
    ChildGuard::spawn(
        Command::new(env!("CARGO_BIN_EXE_uam-estimator"))
            .args(["--ipc-prefix", prefix])
            .env_remove("NOTIFY_SOCKET")
            .env_remove("WATCHDOG_USEC")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null()),
    )
    .expect("run uam-estimator")
}

#[test]
fn without_mocap_the_estimator_says_error_and_a_second_one_on_its_prefix_refuses_to_start() {
    use std::time::{Duration, Instant};
    use uam_msgs::{ServiceState, topics};
    let prefix = unique_prefix("est-solo");
    let ipc = uam_runtime::Ipc::new("est-test", &prefix).unwrap();
    let health = ipc.subscriber(&topics::health("estimator")).unwrap();
    let mut first = start(&prefix);
    // No mocap at all: health says Error, with the reason.
    let start_t = Instant::now();
    let mut seen = None;
    while start_t.elapsed() < Duration::from_secs(10) && seen.is_none() {
        seen = health.latest().map(|h| h.msg);
        std::thread::sleep(Duration::from_millis(20));
    }
    let h = seen.expect("no health from the estimator");
    assert_eq!(
        ServiceState::from_u64(h.state),
        ServiceState::Error,
        "{h:?}"
    );
    assert_eq!(h.detail.as_str(), "no mocap");
    // A second estimator of the same stack exits at once, saying why.
    let out = Command::new(env!("CARGO_BIN_EXE_uam-estimator"))
        .args(["--ipc-prefix", &prefix])
        .env_remove("NOTIFY_SOCKET")
        .output()
        .expect("run uam-estimator");
    assert!(!out.status.success(), "a second estimator ran: {out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("already running") && err.contains(&prefix),
        "unclear refusal: {err}"
    );
    // Killed with SIGKILL, the first does not block its restart.
    first.kill().unwrap();
    let mut again = start(&prefix);
    std::thread::sleep(Duration::from_millis(1500));
    assert!(again.alive(), "the restart after SIGKILL did not stay up");
}
