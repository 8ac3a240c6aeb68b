//! The systemd units and their install script: `systemd-analyze verify`
//! without a single line of output (it only warns on an unknown key), a
//! `--dry-run` that lists exactly what an install writes, a `--prefix`
//! install whose units point inside the prefix, and the deployment rules of
//! every unit.

use std::collections::BTreeSet;
use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use uam_system_tests::procs::{BINARIES, SERVICES, repo_root};

const TARGET: &str = "uam.target";
/// The template unit that reports a unit systemd gave up on.
const FAILURE: &str = "uam-failure@.service";

fn units() -> Vec<String> {
    SERVICES
        .iter()
        .map(|s| format!("{s}.service"))
        .chain([TARGET.to_string(), FAILURE.to_string()])
        .collect()
}

fn systemd_analyze() -> Option<PathBuf> {
    let in_path = std::env::var_os("PATH").and_then(|p| {
        std::env::split_paths(&p)
            .map(|d| d.join("systemd-analyze"))
            .find(|p| p.is_file())
    });
    in_path.or_else(|| {
        let p = PathBuf::from("/usr/bin/systemd-analyze");
        p.is_file().then_some(p)
    })
}

/// Everything `systemd-analyze verify` says about one unit in `dir`, and
/// whether it exited 0.
fn verify(analyze: &Path, dir: &Path, unit: &str) -> (bool, String) {
    let out = Command::new(analyze)
        .arg("verify")
        .arg(format!("./{unit}"))
        .current_dir(dir)
        .env("SYSTEMD_LOG_COLOR", "0")
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

/// Every unit in `dir` verifies with exit status 0 and no output at all.
fn assert_all_verify(analyze: &Path, dir: &Path) {
    for unit in units() {
        let (ok, text) = verify(analyze, dir, &unit);
        assert!(
            ok && text.trim().is_empty(),
            "systemd-analyze verify {unit} (in {}): exit ok = {ok}, output:\n{text}",
            dir.display()
        );
    }
}

/// Executables standing in for the binaries: `verify` only checks that
/// ExecStart= names an executable, and copies of the real debug binaries
/// would be large.
fn stand_in_bins(tmp: &Path) -> PathBuf {
    let dir = tmp.join("built");
    fs::create_dir_all(&dir).unwrap();
    for b in BINARIES {
        let p = dir.join(b);
        fs::write(&p, "#!/bin/sh\nexit 0\n").unwrap();
        fs::set_permissions(&p, fs::Permissions::from_mode(0o755)).unwrap();
    }
    dir
}

fn install_script(args: &[&str]) -> Output {
    Command::new("bash")
        .arg(repo_root().join("systemd/install.sh"))
        .args(args)
        .env_remove("CARGO_TARGET_DIR")
        .output()
        .unwrap()
}

/// Runs the install script, asserts it succeeded, returns its action lines
/// (without the `#` notes).
fn run_install(args: &[&str]) -> Vec<String> {
    let out = install_script(args);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "install.sh {args:?} failed: {}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(str::to_string)
        .collect()
}

/// The paths of `file`/`link`/`remove` lines (`kinds`), relative to `root`.
fn listed(lines: &[String], kinds: &[&str], root: &Path) -> BTreeSet<PathBuf> {
    lines
        .iter()
        .filter_map(|l| {
            let (kind, rest) = l.split_once(' ')?;
            kinds.contains(&kind).then_some(rest)
        })
        .map(|rest| {
            let path = rest.split(" -> ").next().unwrap_or(rest);
            let p = Path::new(path);
            assert!(p.starts_with(root), "{path} is outside {}", root.display());
            p.strip_prefix(root).unwrap().to_path_buf()
        })
        .collect()
}

/// Files and symbolic links under `root`, relative to it.
fn tree(root: &Path) -> BTreeSet<PathBuf> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeSet<PathBuf>) {
        let Ok(entries) = fs::read_dir(dir) else {
            return;
        };
        for e in entries {
            let p = e.unwrap().path();
            let meta = fs::symlink_metadata(&p).unwrap();
            if meta.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(p.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    let mut out = BTreeSet::new();
    walk(root, root, &mut out);
    out
}

/// Installs into `<tmp>/root` with `--rt`; returns the prefix.
fn prefix_install(tmp: &Path) -> PathBuf {
    let bins = stand_in_bins(tmp);
    let prefix = tmp.join("root");
    run_install(&[
        "--prefix",
        prefix.to_str().unwrap(),
        "--bin-dir",
        bins.to_str().unwrap(),
        "--rt",
    ]);
    prefix
}

/// `key=value` entries of a unit file, by section.
fn entries(text: &str) -> Vec<(String, String, String)> {
    let mut section = String::new();
    let mut out = Vec::new();
    for line in text.lines().map(str::trim) {
        if line.starts_with('#') || line.is_empty() {
            continue;
        }
        if let Some(s) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = s.to_string();
        } else if let Some((k, v)) = line.split_once('=') {
            out.push((section.clone(), k.trim().to_string(), v.trim().to_string()));
        }
    }
    out
}

fn values<'a>(e: &'a [(String, String, String)], key: &str) -> Vec<&'a str> {
    e.iter()
        .filter(|(_, k, _)| k == key)
        .map(|(_, _, v)| v.as_str())
        .collect()
}

#[test]
fn every_unit_verifies_without_a_single_warning() {
    let Some(analyze) = systemd_analyze() else {
        println!("skipped: no systemd-analyze");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let prefix = prefix_install(tmp.path());
    // The installed units, with the real-time drop-in enabled for each.
    assert_all_verify(&analyze, &prefix.join("etc/systemd/system"));
}

#[test]
fn the_lint_fails_on_an_unknown_key_that_verify_only_warns_about() {
    let Some(analyze) = systemd_analyze() else {
        println!("skipped: no systemd-analyze");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let prefix = prefix_install(tmp.path());
    let dir = prefix.join("etc/systemd/system");
    let unit = dir.join("uam-planner.service");
    let text = fs::read_to_string(&unit).unwrap();
    assert!(text.contains("\nRestart=always\n"));
    fs::write(
        &unit,
        text.replace("\nRestart=always\n", "\nRestartt=always\n"),
    )
    .unwrap();
    let (ok, out) = verify(&analyze, &dir, "uam-planner.service");
    assert!(ok, "verify exits 0 on an unknown key: {out}");
    assert!(
        out.contains("Restartt"),
        "verify says nothing about the unknown key: {out:?}"
    );
}

#[test]
fn dry_run_lists_exactly_what_a_prefix_install_writes() {
    let tmp = tempfile::tempdir().unwrap();
    let bins = stand_in_bins(tmp.path());
    let (dry_root, real_root) = (tmp.path().join("dry"), tmp.path().join("real"));
    let args = |root: &Path| {
        vec![
            "--prefix".to_string(),
            root.to_str().unwrap().to_string(),
            "--bin-dir".to_string(),
            bins.to_str().unwrap().to_string(),
            "--rt".to_string(),
        ]
    };
    let mut dry_args = args(&dry_root);
    dry_args.push("--dry-run".into());
    let dry = run_install(&dry_args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        !dry_root.exists(),
        "--dry-run created {}",
        dry_root.display()
    );

    let real = run_install(
        &args(&real_root)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    let written = tree(&real_root);
    let promised = listed(&dry, &["file", "link"], &dry_root);
    assert_eq!(promised, written, "dry run vs. what the install wrote");
    // The same actions in the same order, only the prefix differs.
    let dry_lines: Vec<String> = dry
        .iter()
        .map(|l| l.replace(dry_root.to_str().unwrap(), "<P>"))
        .collect();
    let real_lines: Vec<String> = real
        .iter()
        .map(|l| l.replace(real_root.to_str().unwrap(), "<P>"))
        .collect();
    assert_eq!(dry_lines, real_lines);

    for b in BINARIES {
        assert!(written.contains(&Path::new("bin").join(b)), "no bin/{b}");
    }
    for u in units() {
        assert!(written.contains(&Path::new("etc/systemd/system").join(&u)));
    }
    for f in [
        "etc/uam/uam.env",
        "etc/uam/uam-rt.conf",
        "etc/uam/airframes/paper-uam.toml",
        "etc/iceoryx2/iceoryx2.toml",
        "etc/udev/rules.d/99-uam-serial.rules",
        "etc/tmpfiles.d/uam.conf",
    ] {
        assert!(written.contains(Path::new(f)), "no {f}");
    }
}

#[test]
fn a_prefix_install_points_inside_the_prefix_and_still_verifies() {
    let tmp = tempfile::tempdir().unwrap();
    let prefix = prefix_install(tmp.path());
    let p = prefix.to_str().unwrap();
    let unit_dir = prefix.join("etc/systemd/system");
    for s in SERVICES {
        let text = fs::read_to_string(unit_dir.join(format!("{s}.service"))).unwrap();
        let e = entries(&text);
        assert_eq!(values(&e, "ExecStart"), [format!("{p}/bin/{s}")], "{s}");
        assert_eq!(
            values(&e, "EnvironmentFile"),
            [format!("{p}/etc/uam/uam.env")],
            "{s}"
        );
        assert!(!text.contains("/usr/local/"), "{s} still names /usr/local");
        let exe = PathBuf::from(format!("{p}/bin/{s}"));
        assert!(fs::metadata(&exe).unwrap().permissions().mode() & 0o111 != 0);
        // The real-time drop-in is a link to the one file in etc/uam, for
        // the control path; the recorder has none.
        let drop_in = unit_dir.join(format!("{s}.service.d/uam-rt.conf"));
        if s == "uam-recorder" {
            assert!(fs::symlink_metadata(&drop_in).is_err(), "{s} is real-time");
        } else {
            let link = fs::read_link(&drop_in).unwrap();
            assert_eq!(link, prefix.join("etc/uam/uam-rt.conf"));
        }
    }
    let env = fs::read_to_string(prefix.join("etc/uam/uam.env")).unwrap();
    let airframe = env
        .lines()
        .find_map(|l| l.strip_prefix("UAM_AIRFRAME="))
        .unwrap();
    assert_eq!(airframe, format!("{p}/etc/uam/airframes/paper-uam.toml"));
    assert_eq!(
        fs::read(airframe).unwrap(),
        fs::read(repo_root().join("hardware-config/airframes/paper-uam.toml")).unwrap()
    );
    match systemd_analyze() {
        Some(analyze) => assert_all_verify(&analyze, &unit_dir),
        None => println!("skipped verify: no systemd-analyze"),
    }
}

#[test]
fn a_system_dry_run_names_the_standard_places() {
    let tmp = tempfile::tempdir().unwrap();
    let bins = stand_in_bins(tmp.path());
    let lines = run_install(&["--dry-run", "--bin-dir", bins.to_str().unwrap()]);
    // Configuration that exists on this machine is kept, not listed as written.
    let named = listed(&lines, &["file", "keep"], Path::new("/"));
    for b in BINARIES {
        assert!(named.contains(&Path::new("usr/local/bin").join(b)), "{b}");
    }
    for u in units() {
        assert!(
            named.contains(&Path::new("etc/systemd/system").join(&u)),
            "{u}"
        );
    }
    for f in [
        "etc/uam/uam.env",
        "etc/iceoryx2/iceoryx2.toml",
        "etc/udev/rules.d/99-uam-serial.rules",
    ] {
        assert!(named.contains(Path::new(f)), "{f}: {lines:?}");
    }
    let has_user = Command::new("getent")
        .args(["passwd", "uam"])
        .output()
        .is_ok_and(|o| o.status.success());
    assert_eq!(
        lines.iter().any(|l| l == "user uam"),
        !has_user,
        "creates the user uam exactly when it is missing: {lines:?}"
    );
}

#[test]
fn reinstall_keeps_edited_configuration_and_uninstall_removes_the_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let prefix = prefix_install(tmp.path());
    let p = prefix.to_str().unwrap();
    let bins = tmp.path().join("built");
    let env = prefix.join("etc/uam/uam.env");
    let edited = "UAM_AIRFRAME=/srv/mine.toml\n";
    fs::write(&env, edited).unwrap();
    let again = run_install(&["--prefix", p, "--bin-dir", bins.to_str().unwrap()]);
    assert!(
        again.contains(&format!("keep {}", env.display())),
        "{again:?}"
    );
    assert_eq!(fs::read_to_string(&env).unwrap(), edited);

    let before = tree(&prefix);
    let dry = run_install(&["--uninstall", "--prefix", p, "--dry-run"]);
    assert_eq!(tree(&prefix), before, "--dry-run removed something");
    let removed = run_install(&["--uninstall", "--prefix", p]);
    assert_eq!(dry, removed);
    let left = tree(&prefix);
    let listed_removed = listed(&removed, &["remove"], &prefix);
    assert_eq!(
        before.difference(&left).cloned().collect::<BTreeSet<_>>(),
        listed_removed
    );
    for f in &left {
        assert!(
            f.starts_with("etc/uam") || f.starts_with("etc/iceoryx2"),
            "uninstall left {} behind",
            f.display()
        );
    }
    assert!(left.contains(Path::new("etc/uam/uam.env")));

    run_install(&["--uninstall", "--purge", "--prefix", p]);
    assert_eq!(tree(&prefix), BTreeSet::new(), "--purge left files");
}

#[test]
fn units_follow_the_deployment_rules() {
    let dir = repo_root().join("systemd");
    for s in SERVICES {
        let text = fs::read_to_string(dir.join(format!("{s}.service"))).unwrap();
        let e = entries(&text);
        let one = |k: &str| {
            let v = values(&e, k);
            assert_eq!(v.len(), 1, "{s}: {k}= {v:?}");
            v[0].to_string()
        };
        assert_eq!(one("Type"), "notify", "{s}");
        assert!(!one("WatchdogSec").is_empty(), "{s}");
        // Any exit of a control-path service (and the recorder) is a fault:
        // a clean one too (exit 0, an external SIGTERM).
        assert_eq!(one("Restart"), "always", "{s}");
        assert!(!one("StartLimitIntervalSec").is_empty(), "{s}");
        assert!(!one("StartLimitBurst").is_empty(), "{s}");
        assert_eq!(one("RemoveIPC"), "no", "{s}");
        assert_eq!(one("PrivateTmp"), "no", "{s}");
        assert!(values(&e, "DynamicUser").is_empty(), "{s}");
        assert_eq!(one("PartOf"), TARGET, "{s}");
        assert_eq!(one("User"), "uam", "{s}");
        assert_eq!(one("Group"), "uam", "{s}");
        assert_eq!(one("ExecStart"), format!("/usr/local/bin/{s}"), "{s}");
        assert_eq!(one("EnvironmentFile"), "/etc/uam/uam.env", "{s}");
        assert_eq!(one("StandardError"), "journal", "{s}");
        assert_eq!(one("WantedBy"), TARGET, "{s}");
        let rw: Vec<&str> = values(&e, "ReadWritePaths")
            .iter()
            .flat_map(|v| v.split_whitespace())
            .collect();
        assert!(
            rw.contains(&"/dev/shm") && rw.contains(&"/tmp/iceoryx2"),
            "{s}"
        );
        let families = one("RestrictAddressFamilies");
        assert!(families.split_whitespace().any(|f| f == "AF_UNIX"), "{s}");
        let after = values(&e, "After").join(" ");
        let after: Vec<&str> = after.split_whitespace().collect();
        match s {
            "uam-planner" => assert!(after.contains(&"uam-estimator.service")),
            // The drivers start independently of the estimator and planner.
            _ => assert!(
                !after.iter().any(|u| u.starts_with("uam-")),
                "{s}: After={after:?}"
            ),
        }
        if s == "uam-arm-driver" || s == "uam-mavlink-bridge" {
            for f in ["AF_CAN", "AF_NETLINK", "AF_INET"] {
                assert!(families.contains(f), "{s}: {families}");
            }
            let devices = values(&e, "DeviceAllow").join(",");
            for d in ["char-ttyUSB", "char-ttyACM", "char-ttyS"] {
                assert!(devices.contains(d), "{s}: {devices}");
            }
        }
    }
    // Enabling the target enables every service, and each joins the target
    // through its own WantedBy=, so a disabled service stays out.
    let target = entries(&fs::read_to_string(dir.join(TARGET)).unwrap());
    let also = values(&target, "Also").join(" ");
    assert!(values(&target, "Wants").is_empty() && values(&target, "Requires").is_empty());
    for s in SERVICES {
        assert!(also.contains(&format!("{s}.service")), "{TARGET} Also= {s}");
    }
    let rt = entries(&fs::read_to_string(dir.join("uam-rt.conf")).unwrap());
    for k in [
        "CPUSchedulingPolicy",
        "CPUSchedulingPriority",
        "CPUAffinity",
        "LimitRTPRIO",
        "LimitMEMLOCK",
    ] {
        assert_eq!(values(&rt, k).len(), 1, "uam-rt.conf: {k}");
    }
    assert_eq!(values(&rt, "CPUSchedulingPolicy"), ["fifo"]);
}

#[test]
fn units_wait_for_their_devices_and_report_a_final_failure() {
    let dir = repo_root().join("systemd");
    for s in SERVICES {
        let e = entries(&fs::read_to_string(dir.join(format!("{s}.service"))).unwrap());
        assert_eq!(values(&e, "OnFailure"), ["uam-failure@%n.service"], "{s}");
    }
    let f = entries(&fs::read_to_string(dir.join(FAILURE)).unwrap());
    assert_eq!(values(&f, "Type"), ["oneshot"]);
    let exec = values(&f, "ExecStart").join(" ");
    assert!(exec.contains("%i") && exec.contains("err"), "{exec}");
    // The arm driver waits for the servo bus of the shipped airframe: the
    // device unit of its path, required and ordered before it.
    let airframe =
        fs::read_to_string(repo_root().join("hardware-config/airframes/paper-uam.toml")).unwrap();
    let device = airframe
        .lines()
        .find_map(|l| l.trim().strip_prefix("device = \""))
        .and_then(|l| l.split('"').next())
        .expect("the airframe names its servo device");
    let unit = format!(
        "{}.device",
        device.trim_start_matches('/').replace('/', "-")
    );
    let d = entries(&fs::read_to_string(dir.join("uam-arm-driver-device.conf")).unwrap());
    assert_eq!(values(&d, "Requires"), [unit.as_str()]);
    assert_eq!(values(&d, "After"), [unit.as_str()]);
    // The install links it as a drop-in, and removes the link again.
    let tmp = tempfile::tempdir().unwrap();
    let prefix = prefix_install(tmp.path());
    let link = prefix.join("etc/systemd/system/uam-arm-driver.service.d/device.conf");
    assert_eq!(
        fs::read_link(&link).unwrap(),
        prefix.join("etc/uam/uam-arm-driver-device.conf")
    );
    assert!(prefix.join("etc/systemd/system").join(FAILURE).is_file());
    run_install(&["--uninstall", "--prefix", prefix.to_str().unwrap()]);
    assert!(fs::symlink_metadata(&link).is_err());
    assert!(!prefix.join("etc/systemd/system").join(FAILURE).exists());
}

/// The optional unit of the Zenoh bridge (built only with its feature).
const OPTIONAL: &str = "uam-zenoh-bridge";

#[test]
fn the_zenoh_bridge_unit_is_optional_installed_when_built_and_verifies() {
    let dir = repo_root().join("systemd");
    let text = fs::read_to_string(dir.join(format!("{OPTIONAL}.service"))).unwrap();
    let e = entries(&text);
    assert_eq!(values(&e, "Type"), ["notify"]);
    assert_eq!(values(&e, "Restart"), ["on-failure"]);
    assert_eq!(values(&e, "RemoveIPC"), ["no"]);
    assert_eq!(values(&e, "PrivateTmp"), ["no"]);
    assert_eq!(values(&e, "PartOf"), [TARGET]);
    assert_eq!(values(&e, "WantedBy"), [TARGET]);
    assert_eq!(values(&e, "User"), ["uam"]);
    assert_eq!(values(&e, "OnFailure"), ["uam-failure@%n.service"]);
    assert_eq!(
        values(&e, "ExecStart"),
        [format!("/usr/local/bin/{OPTIONAL}")]
    );
    assert!(values(&e, "Requires").is_empty());
    assert!(!values(&e, "WatchdogSec").is_empty());
    // No onboard service waits for it.
    let after = values(&e, "After").join(" ");
    assert!(!after.contains("uam-"), "{after}");
    let families = values(&e, "RestrictAddressFamilies").join(" ");
    for f in ["AF_UNIX", "AF_INET", "AF_INET6"] {
        assert!(families.contains(f), "{families}");
    }
    // Optional: enabling the target leaves it off.
    let target = fs::read_to_string(dir.join(TARGET)).unwrap();
    assert!(!target.contains(OPTIONAL));

    // Not built: nothing of it installed. Built: binary and unit, and the unit verifies.
    let tmp = tempfile::tempdir().unwrap();
    let prefix = prefix_install(tmp.path());
    assert!(!prefix.join(format!("bin/{OPTIONAL}")).exists());
    let bins = tmp.path().join("built");
    let exe = bins.join(OPTIONAL);
    fs::write(&exe, "#!/bin/sh\nexit 0\n").unwrap();
    fs::set_permissions(&exe, fs::Permissions::from_mode(0o755)).unwrap();
    let with = tmp.path().join("with");
    let lines = run_install(&[
        "--prefix",
        with.to_str().unwrap(),
        "--bin-dir",
        bins.to_str().unwrap(),
    ]);
    let unit = with.join(format!("etc/systemd/system/{OPTIONAL}.service"));
    assert!(
        lines.contains(&format!("file {}", unit.display())),
        "{lines:?}"
    );
    let installed = entries(&fs::read_to_string(&unit).unwrap());
    assert_eq!(
        values(&installed, "ExecStart"),
        [format!("{}/bin/{OPTIONAL}", with.display())]
    );
    if let Some(analyze) = systemd_analyze() {
        let (ok, text) = verify(
            &analyze,
            unit.parent().unwrap(),
            &format!("{OPTIONAL}.service"),
        );
        assert!(ok && text.trim().is_empty(), "verify {OPTIONAL}: {text}");
    }
    let removed = run_install(&["--uninstall", "--prefix", with.to_str().unwrap()]);
    assert!(
        removed.contains(&format!("remove {}", unit.display())),
        "{removed:?}"
    );
    assert!(!unit.exists());
}

#[test]
fn an_install_makes_a_signing_key_for_the_stack_only_and_never_replaces_it() {
    let tmp = tempfile::tempdir().unwrap();
    let prefix = prefix_install(tmp.path());
    let key = prefix.join("etc/uam/mavlink.key");
    let meta = fs::metadata(&key).expect("the install makes etc/uam/mavlink.key");
    assert_eq!(
        meta.permissions().mode() & 0o777,
        0o600,
        "the key is readable by its owner only"
    );
    let first = fs::read(&key).unwrap();
    assert_eq!(first.len(), 32, "32 raw key bytes");
    assert_ne!(first, vec![0u8; 32], "an all-zero key disables signing");
    // The bridge's own loader takes it.
    assert_eq!(
        uam_mavlink_link::load_signing_key(&key).unwrap().to_vec(),
        first
    );

    // A second install keeps the key PX4 was given.
    let bins = tmp.path().join("built");
    let again = run_install(&[
        "--prefix",
        prefix.to_str().unwrap(),
        "--bin-dir",
        bins.to_str().unwrap(),
    ]);
    assert!(
        again.contains(&format!("keep {}", key.display())),
        "{again:?}"
    );
    assert_eq!(fs::read(&key).unwrap(), first);

    // A second prefix gets a key of its own.
    let other = tmp.path().join("other");
    fs::create_dir_all(&other).unwrap();
    let other_prefix = prefix_install(&other);
    assert_ne!(
        fs::read(other_prefix.join("etc/uam/mavlink.key")).unwrap(),
        first
    );
}
