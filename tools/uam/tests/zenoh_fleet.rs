//! `uam sitl --vehicles 2` end to end (feature `zenoh`): two complete
//! stacks, each with its own simulator, target, services and Zenoh bridge,
//! watched from the launcher's ground router and from a separate
//! `uam top --zenoh` process with no shared memory of the vehicles.
//!
//! As root (CI), each vehicle runs in its own network namespace behind a
//! veth pair, and two link cuts are applied: uav2's link goes down for 3 s
//! (the session survives and Zenoh delivers the backlog as a burst, which
//! the freshness rule must drop) and uav1's for 15 s (past the 10 s lease:
//! the session closes and must come back by itself). Without root it runs
//! over loopback, without the cuts.
//!
//! The service binaries are taken from beside `uam` (`UAM_NO_BUILD`), as an
//! install would: `cargo build --workspace --bins --features
//! uam-zenoh-bridge/zenoh` builds them.
#![cfg(feature = "zenoh")]

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::Value;
use uam_test_support::ChildGuard;

const BINARIES: [&str; 6] = [
    "uam-simulator",
    "uam-estimator",
    "uam-planner",
    "uam-arm-driver",
    "uam-mavlink-bridge",
    "uam-zenoh-bridge",
];

/// The `[zenoh]` default the runs use, ms.
const MAX_AGE_MS: f64 = 500.0;

fn port_of(line: &str) -> Option<u16> {
    let rest = line.split("tcp/127.0.0.1:").nth(1)?;
    rest.split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}

#[test]
fn two_vehicles_each_grasp_and_the_ground_sees_both_through_link_cuts() {
    let uam = PathBuf::from(env!("CARGO_BIN_EXE_uam"));
    let dir = uam.parent().unwrap().to_path_buf();
    for b in BINARIES {
        assert!(
            dir.join(b).is_file(),
            "{b} is not built next to uam in {}: run \
             `cargo build --workspace --bins --features uam-zenoh-bridge/zenoh` first",
            dir.display()
        );
    }
    let netns = uam_zenoh_bridge::netns::available();
    let out = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(&uam);
    cmd.args(["sitl", "--vehicles", "2", "--speed", "1", "--out"])
        .arg(out.path())
        .env("UAM_NO_BUILD", "1")
        .env_remove("UAM_SITL_SPEED")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    if netns {
        cmd.args(["--link-cut", "uav2@3+3", "--link-cut", "uav1@3+15"]);
    }
    let mut fleet = ChildGuard::spawn(&mut cmd).expect("start uam sitl --vehicles 2");
    let stdout = fleet.child_mut().stdout.take().unwrap();
    let (tx, rx) = mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            println!("{line}");
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    // The first line names the ground router; then wait until the ground
    // has seen both vehicles.
    let end = Instant::now() + Duration::from_secs(120);
    let mut port = None;
    let mut namespaces = false;
    let mut seen = false;
    while Instant::now() < end && !seen {
        let Ok(line) = rx.recv_timeout(Duration::from_millis(500)) else {
            assert!(fleet.alive(), "uam sitl --vehicles 2 exited early");
            continue;
        };
        if port.is_none() {
            port = port_of(&line);
            namespaces = line.contains("network namespace");
        }
        seen = line.contains("all 2 vehicles seen");
    }
    let port = port.expect("the launcher named its ground router");
    assert!(seen, "the ground did not see both vehicles within 120 s");
    assert_eq!(namespaces, netns, "namespaces used exactly when root");

    // A ground station of its own: another process, Zenoh only.
    let mut top = Command::new(&uam);
    top.args(["top", "--zenoh", &format!("tcp/127.0.0.1:{port}")])
        .args(["--once", "--json", "--window", "2"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    let mut top = ChildGuard::spawn(&mut top).expect("start uam top --zenoh");
    let output = top
        .wait_output(Duration::from_secs(30))
        .unwrap()
        .expect("uam top --zenoh --once finished");
    assert!(output.status.success(), "uam top --zenoh failed");
    let view: Value = serde_json::from_slice(&output.stdout).expect("uam top --json output");
    for v in ["uav1", "uav2"] {
        let rate = view["vehicles"][v]["topics"]["state"]["rate_hz"]
            .as_f64()
            .unwrap_or_else(|| panic!("uam top --zenoh does not list {v}'s state: {view}"));
        assert!(
            (90.0..=150.0).contains(&rate),
            "{v}'s state at {rate} Hz on the ground (120 Hz sent)"
        );
        assert!(
            view["vehicles"][v]["services"]["planner"].is_object(),
            "{v}'s planner health is not seen: {view}"
        );
        // Its sinks' traces, each numbered on its own (two sinks at 120 Hz).
        let traces = view["vehicles"][v]["topics"]["trace/hops"]["rate_hz"]
            .as_f64()
            .unwrap_or(0.0);
        assert!(
            (150.0..=300.0).contains(&traces),
            "{v}'s trace/hops at {traces} Hz"
        );
        // The vehicle's own hop latencies, from its trace/hops.
        let e2e = &view["vehicles"][v]["end_to_end"];
        assert!(
            e2e["count"].as_u64().unwrap_or(0) > 50,
            "{v}'s onboard hops are not shown: {view}"
        );
        assert!(
            e2e["p50_us"]
                .as_f64()
                .is_some_and(|p| p > 0.0 && p < 20_000.0),
            "{v}: end to end {e2e}"
        );
    }

    let status = fleet
        .wait_timeout(Duration::from_secs(240))
        .unwrap()
        .expect("the fleet finished within 240 s");
    assert!(status.success(), "uam sitl --vehicles 2 exited {status}");

    let doc: Value = serde_json::from_str(
        &std::fs::read_to_string(out.path().join("fleet.json")).expect("fleet.json"),
    )
    .unwrap();
    let vehicles = doc["vehicles"].as_array().unwrap();
    assert_eq!(vehicles.len(), 2);
    for v in vehicles {
        let name = v["vehicle"].as_str().unwrap();
        assert_eq!(v["exit_code"], 0, "{name}: {v}");
        let grasp = v["grasp_time_s"].as_f64();
        assert!(grasp.is_some_and(|g| g > 5.0), "{name} did not grasp: {v}");
        let hz = v["state_hz"].as_f64().unwrap();
        // Over the whole run, cuts included (the 15 s cut takes ~half).
        assert!(hz > 40.0 && hz < 150.0, "{name}: state at {hz} Hz: {v}");
        let max_age = v["age_max_ms"].as_f64().unwrap();
        assert!(
            max_age <= MAX_AGE_MS,
            "{name}: a state {max_age} ms old was delivered"
        );
        assert_eq!(v["states_during_cut"], 0, "{name}: states while cut: {v}");
        // The vehicle's own run is complete and its report is its own.
        let report: Value = serde_json::from_str(
            &std::fs::read_to_string(out.path().join(name).join("report.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(report["grasped"], true, "{name}");
        if netns {
            let cuts = v["link_cuts"].as_array().unwrap();
            assert_eq!(cuts.len(), 1, "{name}: {v}");
            let back = cuts[0]["back_after_s"].as_f64();
            assert!(
                back.is_some_and(|b| b <= 2.0),
                "{name}: state back {back:?} s after link-up"
            );
            let lost = cuts[0]["not_delivered"].as_u64().unwrap();
            let secs = cuts[0]["for_s"].as_f64().unwrap();
            assert!(
                lost as f64 >= 0.5 * 120.0 * secs,
                "{name}: only {lost} states missing across a {secs} s cut"
            );
        }
    }
    if netns {
        // The 3 s cut's backlog came as a burst and was refused as stale.
        let uav2 = vehicles.iter().find(|v| v["vehicle"] == "uav2").unwrap();
        assert!(
            uav2["stale_dropped"].as_u64().unwrap() > 0,
            "the 3 s cut's backlog was not seen: {uav2}"
        );
    }
}
