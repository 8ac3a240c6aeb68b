//! `uam mavlink setup-signing` against the emulated autopilot over loopback
//! UDP: the key (a 0600 file) is taken, the autopilot signs with it and
//! drops unsigned setpoints from then on; a change of key needs the
//! current one; a key file open to others is refused before anything is sent.

use std::process::Command;
use std::sync::Arc;

use uam_mavlink_link::messages::{Target, velocity_setpoint};
use uam_mavlink_link::{LinkConfig, MavLink, VelocitySetpoint};
use uam_px4_emu::{EmulatedAutopilot, EmulatorConfig, WallClock};

fn setup_signing(
    url: &str,
    key: &std::path::Path,
    current: Option<&std::path::Path>,
) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_uam"));
    c.args([
        "mavlink",
        "setup-signing",
        "--url",
        url,
        "--timeout-s",
        "3",
        "--key",
    ])
    .arg(key);
    if let Some(k) = current {
        c.arg("--current-key").arg(k);
    }
    c.output().expect("run uam")
}

#[test]
fn setup_signing_gives_the_autopilot_its_key() {
    let dir = tempfile::tempdir().unwrap();
    let (k1, _) = uam_test_support::signing_key_file(dir.path(), "k1.key");
    let (k2, _) = uam_test_support::signing_key_file(dir.path(), "k2.key");
    let ap = EmulatedAutopilot::spawn(
        &LinkConfig::new("udpin:127.0.0.1:0", 1, 1),
        EmulatorConfig::no_ev_needed(),
        Arc::new(WallClock::new()),
    )
    .unwrap();
    let handle = ap.handle();
    let url = format!("udpout:127.0.0.1:{}", ap.local_addr().unwrap().port());
    let out = setup_signing(&url, &k1, None);
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("signed with it"), "{text}");
    assert_eq!(handle.status().stats.signing_setups, 1);
    // Unsigned setpoints are dropped from now on.
    let unsigned = MavLink::open(&LinkConfig::new(url.clone(), 1, 191)).unwrap();
    unsigned
        .send(&velocity_setpoint(
            0,
            Target::default(),
            &VelocitySetpoint::ZERO,
        ))
        .unwrap();
    let ok = uam_test_support::wait_for(std::time::Duration::from_secs(2), || {
        (handle.status().link.rx_bad_signature >= 1).then_some(())
    });
    assert!(ok.is_some());
    assert_eq!(handle.status().stats.setpoints, 0);
    // A new key without the current one is refused by the autopilot.
    let out = setup_signing(&url, &k2, None);
    assert!(!out.status.success());
    assert_eq!(handle.status().stats.signing_setups, 1);
    let out = setup_signing(&url, &k2, Some(&k1));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(handle.status().stats.signing_setups, 2);
    // A key file its group may read is refused, naming the path.
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&k1, std::fs::Permissions::from_mode(0o640)).unwrap();
    }
    let out = setup_signing(&url, &k1, Some(&k2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains(&k1.display().to_string()),
        "{err}"
    );
    assert_eq!(handle.status().stats.signing_setups, 2);
}
