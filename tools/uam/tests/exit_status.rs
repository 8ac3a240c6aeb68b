//! `uam`'s exit statuses and error messages as a script sees them: the
//! binary run as a process, its status and stderr read back.
//!
//! The statuses of a completed `uam sitl` run (0 met, 3 not met) are shown by
//! the SITL runs of `tests/tests/sitl.rs`.

use std::path::Path;
use std::process::{Command, Output};

/// `uam` as installed: a copy alone in `dir`, run without the variables
/// cargo sets for the programs it runs, so that it does not build anything.
fn installed_uam(dir: &Path, args: &[&str]) -> Output {
    let exe = dir.join("uam");
    std::fs::copy(env!("CARGO_BIN_EXE_uam"), &exe).expect("copy uam");
    // A child forked by a parallel test may hold the copy's write handle for
    // a moment (ETXTBSY): try again until it has exec'd or exited.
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
            Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy && tries < 100 => {
                tries += 1;
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            r => return r.expect("run uam"),
        }
    }
}

#[test]
fn sitl_without_its_binaries_fails_with_status_1_naming_the_missing_one() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = installed_uam(dir.path(), &["sitl", "--quiet", "--speed", "50"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("uam-simulator not found next to uam"), "{err}");
    assert!(
        !dir.path().join("runs").exists(),
        "no run folder for a run that never started"
    );
}

#[test]
fn a_wrong_command_line_is_status_2() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = installed_uam(dir.path(), &["sitl", "--expect", "maybe"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--expect"));
}

#[test]
fn the_exit_statuses_are_in_the_help_of_sitl() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = installed_uam(dir.path(), &["sitl", "--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for s in ["Exit status: 0", "; 3 ", "; 1 ", "; 2 "] {
        assert!(help.contains(s), "`{s}` missing from:\n{help}");
    }
}

#[test]
fn an_error_names_its_cause_once() {
    let dir = tempfile::tempdir().expect("temp dir");
    let missing = dir.path().join("no-such-airframe.toml");
    let out = installed_uam(
        dir.path(),
        &[
            "config",
            "check",
            "--airframe",
            missing.to_str().expect("utf-8"),
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no-such-airframe.toml"), "{err}");
    assert_eq!(
        err.matches("No such file or directory").count(),
        1,
        "the cause is printed once: {err}"
    );
}

// Out-of-envelope `--set` values are refused on the command line, with the
// key and the limit, before anything starts: a run that got past the
// airframe would fail on the missing binaries instead.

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
