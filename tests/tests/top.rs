//! `uam top` against a running `uam sitl`: every topic at its configured
//! rate, with its registered publishers and subscribers and the publishers
//! heard from, read from a separate process.
//!
//! In a test binary of its own, started after `sitl.rs` has ended all its
//! stacks. The launcher's stdout is read to the end: when this test let go
//! of it after the ready line, the launcher died on its next progress line
//! (4 s sim) and stopped the stack while `uam top` was still looking, which
//! read as topics at their rates with no publishers (now a system test of
//! its own in `sitl.rs`, and the launcher no longer dies of it).

use serde_json::Value;
use std::process::Command;
use std::time::Duration;
use uam_system_tests::procs::{RunningSitl, find_bin, start_sitl};

#[test]
fn uam_top_lists_every_topic_at_its_rate_against_a_running_sitl() {
    let out = tempfile::tempdir().unwrap();
    let uam = find_bin("uam").unwrap_or_else(|e| panic!("{e}"));
    // Speed 1: sim time runs at wall time, so rates are the configured ones.
    let RunningSitl {
        child: mut sitl,
        prefix,
        lines,
    } = start_sitl(&uam, 1.0, out.path(), Duration::from_secs(60));
    std::thread::sleep(Duration::from_secs(1));
    let top = Command::new(&uam)
        .args([
            "top",
            "--once",
            "--json",
            "--window",
            "3",
            "--ipc-prefix",
            &prefix,
        ])
        .output()
        .expect("run uam top");
    assert!(
        top.status.success(),
        "{}",
        String::from_utf8_lossy(&top.stderr)
    );
    let v: Value = serde_json::from_slice(&top.stdout).expect("uam top --json is JSON");
    // Stop the run cleanly (SIGTERM, as Ctrl-C would), then check.
    let _ = nix_kill(sitl.id());
    let _ = sitl.wait_timeout(Duration::from_secs(30));
    // What the launcher printed, shown with a failure (the harness keeps a
    // passing test's output to itself).
    while let Ok(l) = lines.recv_timeout(Duration::from_millis(300)) {
        eprintln!("uam sitl: {l}");
    }
    eprintln!("uam top: {}", String::from_utf8_lossy(&top.stderr));

    // DESIGN.md §2 at the paper airframe's rates (trace/hops: one per write
    // of each sink, 100 Hz arm + 120 Hz bridge; sim/clock is polled).
    let expected = [
        ("mocap/body", 120.0),
        ("mocap/target", 120.0),
        ("arm/joint_state", 100.0),
        ("autopilot/state", 50.0),
        ("state", 120.0),
        ("plan/body_velocity", 120.0),
        ("plan/joint_velocity", 120.0),
        ("plan/status", 120.0),
        ("trace/hops", 220.0),
        ("health/estimator", 10.0),
        ("health/planner", 10.0),
        ("health/arm-driver", 10.0),
        ("health/mavlink-bridge", 10.0),
        ("health/simulator", 10.0),
    ];
    for (topic, hz) in expected {
        let t = &v["topics"][topic];
        let rate = t["rate_hz"]
            .as_f64()
            .unwrap_or_else(|| panic!("{topic} not listed: {}", v["topics"]));
        assert!(
            (rate - hz).abs() <= 0.1 * hz,
            "{topic}: {rate:.1} Hz, configured {hz} Hz"
        );
        assert!(t["publishers"].as_u64().unwrap() >= 1, "{topic}: {t}");
        assert!(t["heard"].as_u64().unwrap() >= 1, "{topic}: {t}");
    }
    // One publisher per topic, except trace/hops (the arm driver and the
    // MAVLink bridge each trace their writes).
    assert_eq!(v["topics"]["state"]["heard"], 1);
    assert_eq!(v["topics"]["trace/hops"]["heard"], 2);
    // The gripper topic is listed with its publisher; it carries nothing
    // before the grasp (the planner never commands an open by default).
    assert!(v["topics"]["plan/gripper"]["publishers"].as_u64().unwrap() >= 1);
    assert_eq!(v["topics"]["plan/gripper"]["heard"], 0);
    assert!(v["topics"]["sim/clock"]["rate_hz"].as_f64().unwrap() > 100.0);
    // Every hop of the chain, with its percentiles.
    for hop in [
        "simulator.processing",
        "estimator.transport",
        "estimator.processing",
        "planner.transport",
        "planner.processing",
        "arm-driver.transport",
        "arm-driver.processing",
        "mavlink-bridge.transport",
        "mavlink-bridge.processing",
    ] {
        let h = &v["hops"][hop];
        let (p50, p99, max) = (
            h["p50_us"]
                .as_f64()
                .unwrap_or_else(|| panic!("{hop}: {}", v["hops"])),
            h["p99_us"].as_f64().unwrap(),
            h["max_us"].as_f64().unwrap(),
        );
        assert!(h["count"].as_u64().unwrap() > 50, "{hop}");
        assert!(p50 > 0.0 && p50 <= p99 && p99 <= max, "{hop}: {h}");
    }
    assert!(v["end_to_end"]["p50_us"].as_f64().unwrap() > 0.0);
    for s in [
        "estimator",
        "planner",
        "arm-driver",
        "mavlink-bridge",
        "simulator",
    ] {
        assert_eq!(v["services"][s]["state"], "ok", "{s}: {}", v["services"][s]);
    }
}

fn nix_kill(pid: u32) -> nix::Result<()> {
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid as i32),
        nix::sys::signal::Signal::SIGTERM,
    )
}
