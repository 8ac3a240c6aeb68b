//! Out-of-envelope `--set` values are refused on the command line, with the
//! key and the limit, before anything starts.

use std::path::Path;
use std::process::{Command, Output};

/// `uam` as installed: a copy alone in `dir` (no stack binaries next to
/// it), run without the variables cargo sets, so that it builds nothing.
/// A run that got past the airframe would fail on the missing binaries.
fn installed_uam(dir: &Path, args: &[&str]) -> Output {
    let exe = dir.join("uam");
    std::fs::copy(env!("CARGO_BIN_EXE_uam"), &exe).expect("copy uam");
    let mut tries = 0;
    loop {
        let out = Command::new(&exe)
            .args(args)
            .current_dir(dir)
            .env_remove("CARGO")
            .env_remove("CARGO_MANIFEST_DIR")
            .env_remove("CARGO_PKG_NAME")
            .output();
        match out {
            // A child forked by a parallel test may hold the copy's write
            // handle for a moment (ETXTBSY).
            Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy && tries < 100 => {
                tries += 1;
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            r => return r.expect("run uam"),
        }
    }
}

#[test]
fn sitl_refuses_out_of_envelope_overrides_naming_the_key_and_the_limit_before_starting() {
    let cases = [
        (
            "body.velocity_mps=[[-30,30],[-30,30],[-1,1]]",
            "body.velocity_mps[0]: -30 is beyond the physical envelope [-1, 1] m/s",
        ),
        (
            "timeouts.mocap_ms=1e9",
            "timeouts.mocap_ms: 1000000000 is beyond the physical envelope [0, 250] ms",
        ),
    ];
    for (set, said) in cases {
        let dir = tempfile::tempdir().expect("temp dir");
        let out = installed_uam(
            dir.path(),
            &["sitl", "--quiet", "--speed", "50", "--set", set],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{set}: {err}");
        assert!(err.contains(said), "{set}: `{err}` lacks `{said}`");
        // Refused at the airframe, before looking for the stack's binaries
        // or writing a run folder.
        assert!(!err.contains("not found next to uam"), "{err}");
        assert!(!dir.path().join("runs").exists());
    }
}

#[test]
fn config_check_refuses_an_out_of_envelope_override() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = installed_uam(
        dir.path(),
        &["config", "check", "--set", "body.yaw_rate_radps=[-6,6]"],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("body.yaw_rate_radps: -6 is beyond the physical envelope [-1, 1] rad/s"),
        "{err}"
    );
}
