//! The README's main job, `uam sitl`, run end to end as a user runs it: the
//! simulator and the four services as processes on a sim clock at a high
//! speed factor, then the run folder's report checked against the paper's
//! grasp experiment.
//!
//! - paper mode grasps within 2 cm, with no velocity-bound violation, the
//!   CoG centred (< 5 mm) when the target starts to move, q2 on its limit
//!   (the paper's Fig. 5) but never past it, and no chattering reference;
//! - the same scenario at two speed factors grasps within 0.5 s of sim time;
//! - hard-limit mode never passes a limit; the weighted QP does not grasp
//!   (it trades the EE task against the joint-limit task, runs the arm into
//!   its limits and is held there by the driver); NSB breaks the bounds;
//! - the exit status says whether the run met its `--expect`: 0 for paper
//!   and hard-limit mode (grasp within the bounds), 0 for the weighted QP
//!   run with `--expect none`, 3 for NSB run with the default `--expect grasp`;
//! - the run folder holds the MCAP recording, the five plots and the trace
//!   events, and `uam report` regenerates the report from the recording;
//! - a run whose console closes (stdout's reader gone) still completes;
//! - an external `kill -TERM` of the planner and of the arm driver
//!   mid-mission is followed by a restart (`Restart=always`) and the grasp;
//! - a fault that does not fit the airframe or scenario is refused before
//!   anything starts;
//! - `runtime.rt_priority` and `runtime.cpus` reach the control path and
//!   not the launcher.
//!
//! The runs share the machine's two cores, so they run one at a time
//! (`uam top` against a running stack is in `top.rs`).

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Duration;
use uam_system_tests::procs::{ChildGuard, find_bin};

/// One SITL run at a time.
static SERIAL: Mutex<()> = Mutex::new(());

/// The wall-clock limit of one run (32 s sim at ≥ 4×, plus start and report).
const RUN_TIMEOUT: Duration = Duration::from_secs(180);

/// q2's upper limit in the paper's airframe, rad.
const Q2_MAX: f64 = 1.25;

/// Runs `uam sitl --mode MODE --speed SPEED` into `out`, checks that it
/// exits 0 (completed, and grasped within the bounds), and returns its report.
fn sitl(mode: &str, speed: f64, out: &Path) -> Value {
    sitl_expecting(mode, speed, out, &[], 0)
}

/// Runs `uam sitl --mode MODE --speed SPEED EXTRA...` into `out`, checks its
/// exit status, and returns its report.
fn sitl_expecting(mode: &str, speed: f64, out: &Path, extra: &[&str], code: i32) -> Value {
    let _one = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let uam = find_bin("uam").unwrap_or_else(|e| panic!("{e}"));
    let mut child = ChildGuard::spawn(
        Command::new(&uam)
            .args(["sitl", "--quiet", "--mode", mode, "--speed"])
            .arg(speed.to_string())
            .args(extra)
            .arg("--out")
            .arg(out)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    )
    .expect("start uam sitl");
    let status = child
        .wait_timeout(RUN_TIMEOUT)
        .expect("wait for uam sitl")
        .unwrap_or_else(|| panic!("uam sitl --mode {mode} did not finish in {RUN_TIMEOUT:?}"));
    let mut err = String::new();
    if let Some(mut e) = child.child_mut().stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut err);
    }
    assert_eq!(
        status.code(),
        Some(code),
        "uam sitl --mode {mode} {extra:?} ended {status}, expected status {code}:\n{err}\nlogs: {}",
        logs(out)
    );
    read_report(out)
}

fn read_report(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("report.json"))
        .unwrap_or_else(|e| panic!("{}/report.json: {e}", dir.display()));
    serde_json::from_str(&text).expect("report.json is JSON")
}

/// The tails of the children's logs, for a failure message.
fn logs(out: &Path) -> String {
    let mut s = String::new();
    if let Ok(rd) = std::fs::read_dir(out.join("logs")) {
        for e in rd.flatten() {
            let text = std::fs::read_to_string(e.path()).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(8).collect();
            s.push_str(&format!("\n== {}\n", e.path().display()));
            for l in tail.iter().rev() {
                s.push_str(l);
                s.push('\n');
            }
        }
    }
    s
}

fn f(r: &Value, key: &str) -> f64 {
    r[key]
        .as_f64()
        .unwrap_or_else(|| panic!("report: `{key}` is not a number: {}", r[key]))
}

fn n(r: &Value, key: &str) -> u64 {
    r[key]
        .as_u64()
        .unwrap_or_else(|| panic!("report: `{key}` is not a count: {}", r[key]))
}

fn grasped(r: &Value) -> bool {
    r["grasped"].as_bool().expect("report: grasped is a bool")
}

fn q2_max(r: &Value) -> f64 {
    r["joint_range_rad"]["q2"][1]
        .as_f64()
        .expect("report: joint_range_rad.q2")
}

fn summary(r: &Value) -> String {
    format!(
        "grasped {} at {} err {} violations {} cog {} chatter {} excess {} q2max {}",
        r["grasped"],
        r["grasp_time_s"],
        r["ee_error_at_grasp_m"],
        r["velocity_bound_violations"],
        r["cog_shift_at_motion_start_m"],
        r["chatter_flips"],
        r["joint_limit_max_excess_rad"],
        r["joint_range_rad"]["q2"],
    )
}

/// What every mode must do: complete, with finite references and every
/// measured joint inside its limits (the arm driver clamps, whatever the
/// planner asks).
fn check_common(r: &Value, mode: &str) {
    assert_eq!(r["mode"], mode);
    assert_eq!(r["ended"], "completed", "{}", summary(r));
    assert_eq!(n(r, "non_finite_references"), 0);
    assert!(
        f(r, "joint_limit_max_excess_rad") <= 1e-9,
        "{mode}: a joint passed its limit: {}",
        summary(r)
    );
    assert!(
        r["messages_by_topic"]["plan/body_velocity"]
            .as_u64()
            .unwrap()
            > 1000
    );
}

#[test]
fn paper_mode_grasps_the_moving_target_at_two_speeds() {
    let a = tempfile::tempdir().unwrap();
    let r = sitl("paper", 8.0, a.path());
    check_common(&r, "paper");
    let s = summary(&r);
    assert!(grasped(&r), "{s}");
    assert!(f(&r, "ee_error_at_grasp_m") < 0.02, "{s}");
    assert_eq!(n(&r, "velocity_bound_violations"), 0, "{s}");
    assert!(f(&r, "cog_shift_at_motion_start_m") < 0.005, "{s}");
    assert_eq!(n(&r, "chatter_flips"), 0, "{s}");
    assert!(q2_max(&r) > Q2_MAX - 0.005, "q2 reaches its limit: {s}");
    // The grasp happens after the target started moving (10 s) and the
    // approach, and the UAM then rises.
    let t8 = f(&r, "grasp_time_s");
    assert!(t8 > 11.0 && t8 < 30.0, "{s}");
    assert!(r["phase_times_s"]["hold"].as_f64().is_some(), "{s}");

    // The run folder.
    let mcap = std::fs::read(a.path().join("recording.mcap")).unwrap();
    assert!(mcap.starts_with(b"\x89MCAP0\r\n"), "MCAP magic");
    assert!(mcap.ends_with(b"\x89MCAP0\r\n"), "MCAP footer magic");
    for p in [
        "fig4_ee_target.png",
        "fig5_joints.png",
        "fig6_quadrotor.png",
        "fig7_references.png",
        "fig8_cog.png",
    ] {
        let png = std::fs::read(a.path().join("plots").join(p)).unwrap();
        assert!(
            png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000,
            "{p}"
        );
    }
    let trace: Value =
        serde_json::from_slice(&std::fs::read(a.path().join("trace.json")).unwrap()).unwrap();
    let events = trace["traceEvents"].as_array().expect("traceEvents");
    assert!(events.iter().any(|e| e["ph"] == "s") && events.iter().any(|e| e["ph"] == "f"));

    // `uam report` regenerates the same numbers from the recording alone.
    std::fs::remove_file(a.path().join("report.json")).unwrap();
    std::fs::remove_dir_all(a.path().join("plots")).unwrap();
    let st = Command::new(find_bin("uam").unwrap())
        .arg("report")
        .arg(a.path())
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    let again = read_report(a.path());
    assert_eq!(again["grasped"], r["grasped"]);
    assert_eq!(again["grasp_time_s"], r["grasp_time_s"]);
    assert_eq!(again["chatter_flips"], r["chatter_flips"]);
    assert_eq!(
        again["velocity_bound_violations"],
        r["velocity_bound_violations"]
    );
    assert!(a.path().join("plots/fig5_joints.png").is_file());

    // The same scenario at half the speed: the same grasp, in sim time.
    let b = tempfile::tempdir().unwrap();
    let r4 = sitl("paper", 4.0, b.path());
    check_common(&r4, "paper");
    assert!(grasped(&r4), "{}", summary(&r4));
    let t4 = f(&r4, "grasp_time_s");
    assert!(
        (t8 - t4).abs() < 0.5,
        "grasp at {t8:.3} s (8×) and {t4:.3} s (4×)"
    );
}

#[test]
fn hard_limit_mode_grasps_without_passing_a_limit() {
    let d = tempfile::tempdir().unwrap();
    let r = sitl("hard-limits", 8.0, d.path());
    check_common(&r, "hard-limits");
    let s = summary(&r);
    assert!(grasped(&r), "{s}");
    assert!(f(&r, "ee_error_at_grasp_m") < 0.02, "{s}");
    assert_eq!(n(&r, "velocity_bound_violations"), 0, "{s}");
    assert_eq!(n(&r, "chatter_flips"), 0, "{s}");
    assert_eq!(f(&r, "joint_limit_max_excess_rad"), 0.0, "{s}");
}

#[test]
fn the_baselines_are_told_apart_by_the_report() {
    // Weighted QP: no strict priority. The EE task is traded against the
    // weighted joint-limit and CoG tasks; the arm runs into its limits,
    // where the driver holds it, and the EE never gets within tolerance.
    let w = tempfile::tempdir().unwrap();
    // It is run as expected not to grasp: status 0 says it did not.
    let rw = sitl_expecting("weighted", 8.0, w.path(), &["--expect", "none"], 0);
    check_common(&rw, "weighted");
    assert!(!grasped(&rw), "weighted: {}", summary(&rw));
    assert_eq!(n(&rw, "velocity_bound_violations"), 0);

    // NSB: pseudo-inverses without bounds: references beyond the bounds.
    let b = tempfile::tempdir().unwrap();
    // Run as expected to grasp within the bounds, it completes without
    // meeting that: status 3.
    let rn = sitl_expecting("nsb", 8.0, b.path(), &[], 3);
    check_common(&rn, "nsb");
    assert!(
        n(&rn, "velocity_bound_violations") > 100,
        "nsb: {}",
        summary(&rn)
    );
    assert!(f(&rn, "bound_violation_max") > 0.1);
}

/// The fault of a report's `faults` list whose spec is `spec`.
fn fault<'a>(r: &'a Value, spec: &str) -> &'a Value {
    r["faults"]
        .as_array()
        .and_then(|a| a.iter().find(|f| f["spec"] == spec))
        .unwrap_or_else(|| panic!("report: no fault `{spec}` in {}", r["faults"]))
}

fn opt(v: &Value, key: &str) -> Option<f64> {
    v[key].as_f64()
}

#[test]
fn a_planner_killed_in_the_approach_and_after_the_grasp_comes_back_resumes_and_keeps_the_object() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("kills");
    let r = sitl_expecting(
        "paper",
        5.0,
        &out,
        &["--fault", "kill:planner@14", "--fault", "kill:planner@25"],
        0,
    );
    let s = summary(&r);
    assert_eq!(r["restarts"]["uam-planner"], 2, "{s}");
    assert!(grasped(&r), "the grasp still succeeds: {s}");
    assert_eq!(r["object_dropped"], false, "{s}");
    let z = r["object_final_position_m"][2]
        .as_f64()
        .expect("object_final_position_m");
    assert!(z > 0.9, "the object is up in the gripper, at z {z:.2} m");
    assert_eq!(r["unsafe_commands"]["count"], 0, "{}", r["unsafe_commands"]);
    assert_eq!(r["reengaged_without_pilot"], false);
    for spec in ["kill:planner@14", "kill:planner@25"] {
        let k = fault(&r, spec);
        let at = opt(k, "injected_at_s").expect("injected");
        // Back (READY=1) within 1 s of sim time, the sim running at real
        // time while the planner starts again.
        let back = opt(k, "back_at_s").unwrap_or_else(|| panic!("{spec} never back: {k}"));
        assert!(back - at < 1.0, "{spec}: back after {:.2} s", back - at);
        // The bridge holds on its reference timeout (100 ms).
        let safe = opt(k, "safe_at_s").unwrap_or_else(|| panic!("{spec} never safe: {k}"));
        assert!(safe - at < 0.15, "{spec}: safe after {:.3} s", safe - at);
    }
    // The restarted planner resumed the mission (it did not start again
    // from steady): the approach ended in a grasp.
    assert!(opt(fault(&r, "kill:planner@14"), "recovered_at_s").is_some());
    let log = std::fs::read_to_string(out.join("logs/uam-planner.log")).unwrap();
    assert!(
        log.contains("resuming the saved mission in phase approach"),
        "{log}"
    );
    assert!(
        log.contains("resuming the saved mission in phase hold"),
        "{log}"
    );
    let run: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["restart_log"].as_array().map(Vec::len), Some(2));
}

/// The pid of the child of `parent` whose program is `name`.
fn child_named(parent: u32, name: &str) -> Option<u32> {
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid: u32 = e.file_name().to_str()?.parse().ok()?;
        let stat = std::fs::read_to_string(e.path().join("stat")).ok()?;
        let ppid: u32 = stat.rsplit_once(") ")?.1.split(' ').nth(1)?.parse().ok()?;
        let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
        let argv0 = cmd.split(|b| *b == 0).next()?;
        let prog = Path::new(std::str::from_utf8(argv0).ok()?).file_name()?;
        (ppid == parent && prog == name).then_some(pid)
    })
}

/// An external `kill -TERM` (this test's own signal, not a fault of the
/// launcher) of the planner in the approach and of the arm driver after the
/// grasp: each exits cleanly, and its unit's `Restart=always` starts it
/// again after `RestartSec=` (500 ms); the planner resumes the approach, the
/// grasp completes and the object stays in the gripper.
#[test]
fn an_external_sigterm_of_the_planner_and_the_arm_driver_is_restarted_and_the_grasp_completes() {
    use nix::sys::signal::{Signal, kill};
    use nix::unistd::Pid;
    let _one = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sigterm");
    let uam = find_bin("uam").unwrap_or_else(|e| panic!("{e}"));
    let mut run = uam_system_tests::procs::start_sitl(&uam, 5.0, &out, RUN_TIMEOUT);
    let launcher = run.child.child_mut().id();
    let ipc = uam_runtime::Ipc::new("sigterm-test", &run.prefix).expect("iceoryx2 node");
    let clock = ipc
        .subscriber(&uam_msgs::topics::SIM_CLOCK)
        .expect("sim/clock");
    let mut sent = Vec::new();
    for (at_s, service) in [(14.0, "uam-planner"), (25.0, "uam-arm-driver")] {
        let start = std::time::Instant::now();
        loop {
            let sim_s = clock.latest().map_or(0.0, |c| c.msg.sim_ns as f64 * 1e-9);
            if sim_s >= at_s {
                break;
            }
            assert!(
                start.elapsed() < RUN_TIMEOUT,
                "sim time never reached {at_s} s"
            );
            std::thread::sleep(Duration::from_millis(2));
        }
        let pid = child_named(launcher, service)
            .unwrap_or_else(|| panic!("no {service} under the launcher (pid {launcher})"));
        kill(Pid::from_raw(pid as i32), Signal::SIGTERM).expect("kill -TERM");
        sent.push((service, pid));
    }
    let status = run
        .child
        .wait_timeout(RUN_TIMEOUT)
        .expect("wait for uam sitl")
        .expect("uam sitl finishes");
    let lines: Vec<String> = run.lines.try_iter().collect();
    assert_eq!(
        status.code(),
        Some(0),
        "{status}:\n{}\nlogs: {}",
        lines.join("\n"),
        logs(&out)
    );
    let r = read_report(&out);
    let s = summary(&r);
    assert_eq!(r["ended"], "completed", "{s}");
    for (service, _) in &sent {
        assert_eq!(r["restarts"][service], 1, "{service}: {}", r["restarts"]);
    }
    assert!(grasped(&r), "the grasp completes: {s}");
    assert_eq!(r["object_dropped"], false, "{s}");
    assert_eq!(r["unsafe_commands"]["count"], 0, "{}", r["unsafe_commands"]);
    assert_eq!(r["reengaged_without_pilot"], false);
    // Each was restarted by its policy after a clean ending, RestartSec later.
    let run_json: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    let log = run_json["restart_log"].as_array().expect("restart_log");
    assert_eq!(log.len(), 2, "{log:?}");
    for (rec, (service, _)) in log.iter().zip(&sent) {
        assert_eq!(rec["service"], *service, "{rec}");
        let why = rec["why"].as_str().unwrap_or_default();
        assert!(
            why == "exited with status 0" || why == "was killed by signal SIGTERM",
            "{service}: {why}"
        );
        let down = rec["down_wall_s"].as_f64().expect("ready again");
        assert!(
            (0.5..3.0).contains(&down),
            "{service}: down {down:.2} s (RestartSec=500ms plus its start)"
        );
    }
    let planner = std::fs::read_to_string(out.join("logs/uam-planner.log")).unwrap();
    assert!(
        planner.contains("resuming the saved mission in phase approach"),
        "{planner}"
    );
}

/// A fault that does not fit the run (a joint the 4-joint arm does not
/// have, an end after the scenario's) is refused before anything is built,
/// written or started: `uam sitl` exits 1 at once with the spec and what is
/// wrong, and leaves no run folder (every child logs into it).
#[test]
fn a_fault_that_does_not_fit_the_airframe_is_refused_before_anything_starts() {
    let uam = find_bin("uam").unwrap_or_else(|e| panic!("{e}"));
    let tmp = tempfile::tempdir().unwrap();
    for (spec, says) in [
        (
            "servo-silent:q6@14+1",
            "--fault servo-silent:q6@14+1: the airframe `paper-uam` has no joint q6: its arm has 4 joints (q1 … q4)",
        ),
        (
            "stop:planner@30+5",
            "--fault stop:planner@30+5: ends at 35.0 s, after the scenario",
        ),
    ] {
        let out = tmp.path().join("refused");
        let started = std::time::Instant::now();
        let o = Command::new(&uam)
            .args(["sitl", "--quiet", "--speed", "8", "--fault", spec, "--out"])
            .arg(&out)
            .stdin(Stdio::null())
            .output()
            .expect("run uam sitl");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{spec}: {err}");
        assert!(err.contains(says), "{spec}: {err}");
        assert!(!out.exists(), "{spec}: a run folder was made");
        // No stack start (each process takes a READY=1 of its own).
        assert!(
            started.elapsed() < Duration::from_secs(5),
            "{spec}: refused after {:?}",
            started.elapsed()
        );
    }
}

#[test]
fn a_pilot_override_stops_the_mission_until_the_pilot_switches_back() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("override");
    let r = sitl_expecting(
        "paper",
        5.0,
        &out,
        &[
            "--fault",
            "pilot-override@14",
            "--fault",
            "pilot-offboard@20",
        ],
        0,
    );
    let s = summary(&r);
    let o = fault(&r, "pilot-override@14");
    // Counted by stamps of two processes, each reading the polled sim clock:
    // at 5x a few ms of scheduling on two cores shifts them by a cycle.
    assert_eq!(
        o["mission_cycles_after_mode_change"]
            .as_u64()
            .map(|c| c <= 2),
        Some(true),
        "{o}"
    );
    assert_eq!(r["reengaged_without_pilot"], false, "{s}");
    assert_eq!(r["restarts"].as_object().map(|m| m.len()), Some(0));
    // The mission moves on only after the pilot's switch back at 20 s.
    let rec = opt(o, "recovered_at_s").unwrap_or_else(|| panic!("never recovered: {o}"));
    assert!(
        rec > 20.0,
        "recovered at {rec:.2} s, before the pilot switched back"
    );
    assert!(grasped(&r), "{s}");
    assert!(f(&r, "grasp_time_s") > 20.0, "{s}");
}

/// `uam sitl --mocap KIND` at 8×: the simulator serves its mocap over
/// KIND on 127.0.0.1, `uam-mocap` reads it as the sixth process, and the
/// paper's grasp still succeeds, through a target dropout in the approach
/// (sent as the protocol reports a lost body); the estimator's mocap comes
/// from `uam-mocap` (the traces start there), not from the simulator.
/// When `restart` is given, the mocap server also goes away and comes back
/// in the approach, briefly enough that uam-mocap is connected again before
/// the bridge stops its setpoints (`timeouts.no_reference_ms`, 1 s).
fn grasps_with_mocap_over(kind: &str, restart: Option<&str>) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join(kind);
    let dropout = "mocap-dropout:target@14+0.5";
    let mut args = vec!["--mocap", kind, "--fault", dropout];
    if let Some(r) = restart {
        args.extend(["--fault", r]);
    }
    let r = sitl_expecting("paper", 8.0, &out, &args, 0);
    check_common(&r, "paper");
    let s = summary(&r);
    assert!(grasped(&r), "{kind}: {s}");
    assert!(f(&r, "ee_error_at_grasp_m") < 0.02, "{kind}: {s}");
    assert_eq!(n(&r, "velocity_bound_violations"), 0, "{kind}: {s}");
    // The lost target is seen (VRPN: after three missing reports) and the
    // vehicle held, as with the simulator's own mocap (~0.1 s).
    let d = fault(&r, dropout);
    let detected = opt(d, "detected_at_s").unwrap_or_else(|| panic!("{kind}: {d}"));
    assert!(detected > 14.0 && detected < 14.25, "{kind}: {d}");
    assert!(opt(d, "safe_at_s").is_some_and(|t| t < 14.3), "{kind}: {d}");
    // uam-mocap ran: it published the mocap and its health, unrestarted.
    let topics = &r["messages_by_topic"];
    assert!(
        topics["health/mocap"].as_u64().unwrap_or(0) > 10,
        "{kind}: no health/mocap recorded: {topics}"
    );
    // 32 s at 120 Hz: 3840 frames each.
    for t in ["mocap/body", "mocap/target"] {
        let c = topics[t].as_u64().unwrap_or(0);
        assert!(c > 3000, "{kind}: {t}: {c} samples");
    }
    assert_eq!(
        r["restarts"].as_object().map(|m| m.len()),
        Some(0),
        "{kind}"
    );
    let log = std::fs::read_to_string(out.join("logs/uam-mocap.log")).unwrap();
    assert!(log.contains(&format!("{kind} server")), "{log}");
    if let Some(spec) = restart {
        // The server went away and came back: uam-mocap connected again by
        // itself, the vehicle held meanwhile, and the mission went on.
        let connects = log
            .matches(&format!("connected to the {kind} server"))
            .count();
        assert!(connects >= 2, "{kind}: {connects} connects:\n{log}");
        let d = fault(&r, spec);
        assert!(opt(d, "detected_at_s").is_some(), "{kind}: {d}");
        assert!(
            opt(d, "hold_latency_s").is_some_and(|l| l <= 0.15),
            "{kind}: {d}"
        );
    }
    // The hop table: the chain starts at uam-mocap.
    let hops = &r["latency_us"];
    for hop in ["mocap", "mocap->estimator"] {
        assert!(
            hops[hop]["p50"].as_f64().is_some_and(|v| v >= 0.0),
            "{kind}: no hop `{hop}` in {hops}"
        );
    }
    assert!(
        hops.get("simulator->estimator").is_none(),
        "{kind}: the simulator still publishes mocap: {hops}"
    );
    let hops_jsonl = std::fs::read_to_string(out.join("hops.jsonl")).unwrap();
    assert!(hops_jsonl.lines().count() > 1000);
}

#[test]
fn the_grasp_succeeds_with_mocap_served_over_vrpn_and_through_a_server_restart() {
    grasps_with_mocap_over("vrpn", Some("mocap-restart@12+0.3"));
}

#[test]
fn the_grasp_succeeds_with_mocap_served_over_natnet() {
    grasps_with_mocap_over("natnet", None);
}

/// `uam sitl | head -2`: the console goes away early (a closed terminal, a
/// dropped SSH session). The run goes on to the end, with its report, and
/// the stack is not stopped in the middle of the mission.
#[test]
fn a_run_whose_console_closes_completes_with_its_report() {
    use std::io::{BufRead, BufReader};
    let _one = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let out = tempfile::tempdir().unwrap();
    let uam = find_bin("uam").unwrap_or_else(|e| panic!("{e}"));
    let mut child = ChildGuard::spawn(
        Command::new(&uam)
            .args(["sitl", "--speed", "8", "--out"])
            .arg(out.path())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    )
    .expect("start uam sitl");
    let stdout = child.child_mut().stdout.take().expect("piped stdout");
    let mut lines = BufReader::new(stdout).lines();
    for _ in 0..2 {
        let line = lines.next().expect("a line").expect("readable");
        assert!(line.starts_with("uam sitl:"), "{line}");
    }
    // The reader goes: every later line meets a closed pipe.
    drop(lines);
    let status = child
        .wait_timeout(RUN_TIMEOUT)
        .expect("wait for uam sitl")
        .expect("uam sitl finishes");
    let mut err = String::new();
    if let Some(mut e) = child.child_mut().stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut err);
    }
    assert_eq!(status.code(), Some(0), "{status}:\n{err}");
    let r = read_report(out.path());
    check_common(&r, "paper");
    assert!(grasped(&r), "{}", summary(&r));
}

/// `runtime.rt_priority = 5` and `runtime.cpus = [1]`: the control path
/// (the four services) runs under `SCHED_FIFO` 5 on CPU 1, the simulator
/// under `SCHED_FIFO` 5 on the other CPUs, the launcher with its recorder on
/// the normal scheduler there too, and the mission is the same. As root
/// only (the kernel refuses real-time scheduling to others, and the
/// services then refuse to start, which `libs/runtime/tests/realtime.rs`
/// checks), on two CPUs or more.
#[test]
fn rt_priority_and_cpus_reach_the_control_path_and_not_the_launcher() {
    use std::os::unix::fs::MetadataExt;
    // `/proc/self` belongs to this process's effective user.
    if std::fs::metadata("/proc/self").map_or(true, |m| m.uid() != 0) {
        eprintln!("skipped: SCHED_FIFO needs root here");
        return;
    }
    let ncpu = std::thread::available_parallelism().map_or(1, |n| n.get());
    if ncpu < 2 {
        eprintln!("skipped: runtime.cpus = [1] needs two CPUs");
        return;
    }
    let out = tempfile::tempdir().unwrap();
    let r = sitl_expecting(
        "paper",
        8.0,
        out.path(),
        &[
            "--set",
            "runtime.rt_priority=5",
            "--set",
            "runtime.cpus=[1]",
        ],
        0,
    );
    check_common(&r, "paper");
    assert!(grasped(&r), "{}", summary(&r));
    let sched = r["scheduler"]
        .as_object()
        .expect("scheduler in report.json");
    for p in [
        "uam-estimator",
        "uam-planner",
        "uam-arm-driver",
        "uam-mavlink-bridge",
    ] {
        assert_eq!(sched[p], "SCHED_FIFO 5 on CPU 1", "{p}: {sched:?}");
    }
    let others = if ncpu == 2 {
        " on CPU 0".to_string()
    } else {
        let l: Vec<String> = (0..ncpu)
            .filter(|&c| c != 1)
            .map(|c| c.to_string())
            .collect();
        format!(" on CPUs {}", l.join(","))
    };
    assert_eq!(
        sched["uam-simulator"],
        format!("SCHED_FIFO 5{others}"),
        "{sched:?}"
    );
    assert_eq!(
        sched["uam-sitl"],
        format!("SCHED_OTHER{others}"),
        "{sched:?}"
    );
}

#[test]
fn the_grasp_goes_through_the_gripper_servo_and_waits_for_its_hold() {
    // The shipped airframe's gripper servo (XM430, id 5) is emulated on the
    // arm's bus and driven by the arm driver: the simulator only says when
    // the object is between the jaws, and holds it once the servo reports
    // the hold.
    let a = tempfile::tempdir().unwrap();
    let r = sitl("paper", 8.0, a.path());
    check_common(&r, "paper");
    let s = summary(&r);
    assert!(grasped(&r), "{s}");
    let closed = f(&r, "gripper_closed_s");
    let holding = f(&r, "gripper_holding_s");
    let rise = f(&r, "rise_s");
    let grasp = f(&r, "grasp_time_s");
    // The close goal went to the servo at the grasp; the jaws met the
    // object and the driver measured the hold; only then did the UAM rise.
    assert!(closed > 10.0, "closed at {closed} s: {s}");
    assert!(
        holding > closed,
        "hold at {holding} s, closed at {closed} s"
    );
    assert!(
        (grasp - holding).abs() < 0.1,
        "the object is held when the servo holds: {grasp} vs {holding}"
    );
    assert!(
        rise >= holding + 0.1 - 0.02,
        "the rise waited for the hold: rise {rise} s, hold {holding} s"
    );
    assert!(r["phase_times_s"]["hold"].as_f64().is_some(), "{s}");
}
