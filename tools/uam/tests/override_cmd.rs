//! `uam override status|clear` on a latch file written as the bridge writes it.

use std::process::Command;
use uam_config::override_latch::OverrideLatch;

fn uam(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_uam"))
        .args(args)
        .env_remove("RUNTIME_DIRECTORY")
        .env_remove("UAM_AIRFRAME")
        .output()
        .expect("run uam");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

#[test]
fn override_clear_removes_the_latch_and_status_reports_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let latch = OverrideLatch::in_dir(dir.path());
    latch
        .set("autopilot went from OFFBOARD armed to POSCTL armed")
        .unwrap();
    let (ok, out) = uam(&["override", "status", "--dir", d]);
    assert!(
        ok && out.contains("override latched") && out.contains("POSCTL"),
        "{out}"
    );
    let (ok, out) = uam(&["override", "clear", "--dir", d]);
    assert!(ok && out.contains("override cleared"), "{out}");
    assert_eq!(latch.read(), None);
    let (ok, out) = uam(&["override", "status", "--dir", d]);
    assert!(ok && out.contains("no override latched"), "{out}");
    // Clearing twice is not an error.
    let (ok, _) = uam(&["override", "clear", "--dir", d]);
    assert!(ok);
}
