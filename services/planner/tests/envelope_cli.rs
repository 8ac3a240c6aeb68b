//! The planner binary refuses an out-of-envelope `--set` at start, naming
//! the key and the limit, before it opens any topic.

use std::process::{Command, Stdio};
use std::time::Duration;

use uam_test_support::{ChildGuard, unique_prefix};

#[test]
fn the_planner_refuses_body_velocity_bounds_beyond_the_envelope() {
    let mut planner = ChildGuard::spawn(
        Command::new(env!("CARGO_BIN_EXE_uam-planner"))
            .args(["--ipc-prefix", &unique_prefix("planner-envelope")])
            .args(["--set", "body.velocity_mps=[[-30,30],[-30,30],[-1,1]]"])
            .env_remove("NOTIFY_SOCKET")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    )
    .expect("spawn uam-planner");
    // A planner that accepted the airframe would run until killed (the
    // guard kills it when the test ends).
    let out = planner
        .wait_output(Duration::from_secs(20))
        .expect("wait")
        .expect("uam-planner did not exit: it accepted the airframe");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("body.velocity_mps[0]: -30 is beyond the physical envelope [-1, 1] m/s"),
        "{err}"
    );
}
