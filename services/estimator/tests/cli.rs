//! The estimator binary's command line: the shared options, and a bad
//! override refused at start with the key named.

use std::process::Command;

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
        .args(["--ipc-prefix", &format!("est-cli-{}", std::process::id())])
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
