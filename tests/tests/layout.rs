//! The workspace's layout rules, read from the manifests: simulation code
//! (`sim/`) and the test helpers (`uam-test-support`) never reach a flight
//! build, and the codec and math libraries know nothing of the configuration
//! schema.

use std::fs;

use uam_system_tests::procs::repo_root;

/// The crates in the folders under `dir` (e.g. `services`): (folder, manifest).
fn crates_in(dir: &str) -> Vec<(String, toml::Table)> {
    let root = repo_root().join(dir);
    let mut out: Vec<(String, toml::Table)> = fs::read_dir(&root)
        .unwrap_or_else(|e| panic!("{}: {e}", root.display()))
        .filter_map(|e| e.ok())
        .map(|e| e.path().join("Cargo.toml"))
        .filter(|p| p.is_file())
        .map(|p| {
            let text = fs::read_to_string(&p).unwrap();
            let folder = p.parent().unwrap().strip_prefix(repo_root()).unwrap();
            (folder.display().to_string(), text.parse().unwrap())
        })
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// The package name of a manifest.
fn name(m: &toml::Table) -> String {
    m["package"]["name"].as_str().unwrap().to_owned()
}

/// The dependencies a build of the crate links (not its tests'):
/// `[dependencies]` and `[build-dependencies]`, target-specific ones too.
fn build_deps(m: &toml::Table) -> Vec<String> {
    let mut tables = vec![m.get("dependencies"), m.get("build-dependencies")];
    if let Some(targets) = m.get("target").and_then(|t| t.as_table()) {
        for t in targets.values() {
            tables.push(t.get("dependencies"));
            tables.push(t.get("build-dependencies"));
        }
    }
    tables
        .into_iter()
        .flatten()
        .filter_map(|t| t.as_table())
        .flat_map(|t| t.keys().cloned())
        .collect()
}

#[test]
fn the_simulation_crates_are_all_under_sim() {
    let sim: Vec<String> = crates_in("sim").iter().map(|(_, m)| name(m)).collect();
    for c in ["uam-servo-emu", "uam-px4-emu", "uam-simulator"] {
        assert!(sim.contains(&c.to_owned()), "{c} not under sim/: {sim:?}");
    }
    assert!(!repo_root().join("services/simulator").exists());
}

#[test]
fn no_flight_crate_builds_with_a_simulation_crate() {
    let sim: Vec<String> = crates_in("sim").iter().map(|(_, m)| name(m)).collect();
    let flight: Vec<_> = ["services", "libs"]
        .iter()
        .flat_map(|d| crates_in(d))
        .chain(["shared-types", "hardware-config"].iter().map(|d| {
            let p = repo_root().join(d).join("Cargo.toml");
            (
                d.to_string(),
                fs::read_to_string(p).unwrap().parse().unwrap(),
            )
        }))
        .collect();
    assert!(flight.len() >= 8, "{} flight crates found", flight.len());
    for (folder, m) in &flight {
        let bad: Vec<_> = build_deps(m)
            .into_iter()
            .filter(|d| sim.contains(d))
            .collect();
        assert!(
            bad.is_empty(),
            "{folder} builds with simulation crates {bad:?} (only [dev-dependencies] may name them)"
        );
    }
}

#[test]
fn codec_and_math_libraries_do_not_depend_on_the_config_schema() {
    for folder in [
        "libs/servo-bus",
        "libs/kinematics",
        "libs/mavlink-link",
        "libs/mocap-proto",
        "libs/hqp",
    ] {
        let p = repo_root().join(folder).join("Cargo.toml");
        let m: toml::Table = fs::read_to_string(p).unwrap().parse().unwrap();
        let deps = build_deps(&m);
        assert!(
            !deps.iter().any(|d| d == "uam-config"),
            "{folder} depends on uam-config: {deps:?}"
        );
    }
}

/// Every workspace member but the system tests (test-only themselves):
/// (folder, manifest).
fn members_but_system_tests() -> Vec<(String, toml::Table)> {
    let root: toml::Table = fs::read_to_string(repo_root().join("Cargo.toml"))
        .unwrap()
        .parse()
        .unwrap();
    root["workspace"]["members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap().to_owned())
        .filter(|m| m != "tests")
        .map(|m| {
            let text = fs::read_to_string(repo_root().join(&m).join("Cargo.toml")).unwrap();
            (m, text.parse().unwrap())
        })
        .collect()
}

#[test]
fn the_test_support_crate_is_only_ever_a_dev_dependency() {
    let members = members_but_system_tests();
    assert!(
        members.iter().any(|(_, m)| name(m) == "uam-test-support"),
        "uam-test-support is not a workspace member"
    );
    let users: Vec<&str> = members
        .iter()
        .filter(|(_, m)| {
            m.get("dev-dependencies")
                .and_then(|d| d.as_table())
                .is_some_and(|d| d.contains_key("uam-test-support"))
        })
        .map(|(f, _)| f.as_str())
        .collect();
    assert!(users.len() >= 5, "only {users:?} use the test helpers");
    for (folder, m) in &members {
        assert!(
            !build_deps(m).iter().any(|d| d == "uam-test-support"),
            "{folder} builds with uam-test-support (only [dev-dependencies] may name it)"
        );
    }
}
