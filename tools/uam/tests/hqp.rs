//! `uam hqp solve` and `uam hqp bench` run as processes.

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn uam_stdin(args: &[&str], input: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_uam"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

/// Level 1 wants x0 = 2 (the box caps it at 1) and keeps x2 <= 0.25; level 2
/// wants x0 + x1 = 0; level 3 wants x2 = 0.5 (level 1 caps it at 0.25).
const PROBLEM: &str = r#"{"n": 3, "lower": [-1, -1, null], "upper": [1, 1, null],
  "levels": [{"A": [[1, 0, 0]], "b": [2], "C": [[0, 0, 1]], "c_lower": [null], "c_upper": [0.25]},
             {"A": [[1, 1, 0]], "b": [0]},
             {"A": [[0, 0, 1]], "b": [0.5]}]}"#;

#[test]
fn solves_and_reports_levels() {
    for backend in ["native", "clarabel"] {
        let out = uam_stdin(&["hqp", "solve", "-", "--backend", backend], PROBLEM);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["status"], "solved");
        let x: Vec<f64> = v["x"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!((x[0] - 1.0).abs() < 1e-6, "{x:?}");
        assert!((x[1] + 1.0).abs() < 1e-6, "{x:?}");
        assert!((x[2] - 0.25).abs() < 1e-6, "{x:?}");
        let levels = v["levels"].as_array().unwrap();
        assert_eq!(levels.len(), 3);
        let r1 = levels[0]["residual_norm"].as_f64().unwrap();
        assert!((r1 - 1.0).abs() < 1e-6, "{r1}");
        let r2 = levels[1]["residual_norm"].as_f64().unwrap();
        assert!(r2 < 1e-6, "{r2}");
        let r3 = levels[2]["residual_norm"].as_f64().unwrap();
        assert!((r3 - 0.25).abs() < 1e-6, "{r3}");
        let active = levels[0]["active_bounds"].as_array().unwrap();
        assert!(active.iter().any(|i| i == 0), "{active:?}");
        assert!(v["solve_time_us"].as_f64().unwrap() > 0.0);
        // Exactly the documented keys.
        let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
        assert_eq!(keys.len(), 4, "{keys:?}");
    }
}

#[test]
fn solves_a_file_like_the_library() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.json");
    std::fs::write(&path, PROBLEM).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_uam"))
        .args([
            "hqp",
            "solve",
            path.to_str().unwrap(),
            "--backend",
            "clarabel",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let spec: hqp::ProblemSpec = serde_json::from_str(PROBLEM).unwrap();
    let p = hqp::Problem::try_from(&spec).unwrap();
    let s = hqp::Solver::new(hqp::BackendKind::Clarabel)
        .solve(&p)
        .unwrap();
    for (a, b) in v["x"].as_array().unwrap().iter().zip(s.x.iter()) {
        assert!((a.as_f64().unwrap() - b).abs() < 1e-9);
    }
}

#[test]
fn bad_input_names_the_problem() {
    let cases = [
        (
            r#"{"n": 2, "lower": [0, 0], "upper": [1, 1], "levels": [{"A": [[1, 0, 0]], "b": [1]}]}"#,
            "level 1 A row 0 length",
        ),
        (
            r#"{"n": 2, "lower": [0, 0], "upper": [1, 1], "levels": [{"A": [[1, 0]], "b": [1, 2]}]}"#,
            "level 1 b",
        ),
        (
            r#"{"n": 2, "lower": [0, 0], "upper": [1, 1], "levels": [{"A": [[1, 0]], "b": [NaN]}]}"#,
            "NaN",
        ),
        (
            r#"{"n": 2, "lower": [0, 2], "upper": [1, 1], "levels": [{"A": [[1, 0]], "b": [1]}]}"#,
            "lower bound 2 > upper bound 1 at index 1",
        ),
        (r#"{"n": 2, "lower": [0, 0]"#, "malformed"),
        (r#"{"n": 2, "upper": [1, 1], "levels": []}"#, "lower"),
    ];
    for (input, needle) in cases {
        let out = uam_stdin(&["hqp", "solve", "-"], input);
        assert!(!out.status.success(), "{input} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{input}: {err}");
        assert!(out.stdout.is_empty());
    }
    let out = Command::new(env!("CARGO_BIN_EXE_uam"))
        .args(["hqp", "solve", "/nonexistent/p.json"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/p.json"));
}

#[test]
fn bench_reports_json() {
    let cases = format!(r#"{{"cases": [{PROBLEM}, {PROBLEM}, {PROBLEM}]}}"#);
    let out = uam_stdin(
        &[
            "hqp",
            "bench",
            "-",
            "--backend",
            "clarabel",
            "--reps",
            "4",
            "--json",
        ],
        &cases,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["backend"], "clarabel");
    assert_eq!(v["solves"], 12);
    let (m, p90, p99, max) = (
        v["median_us"].as_f64().unwrap(),
        v["p90_us"].as_f64().unwrap(),
        v["p99_us"].as_f64().unwrap(),
        v["max_us"].as_f64().unwrap(),
    );
    assert!(0.0 < m && m <= p90 && p90 <= p99 && p99 <= max);
    assert_eq!(v["fallbacks"], 0);
    let r = v["residuals"].as_array().unwrap();
    assert_eq!(r.len(), 3);
    assert!((r[0][0].as_f64().unwrap() - 1.0).abs() < 1e-6);

    let table = uam_stdin(&["hqp", "bench", "-", "--reps", "2"], &cases);
    assert!(table.status.success());
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(
        text.contains("median_us") && text.contains("native"),
        "{text}"
    );

    let empty = uam_stdin(&["hqp", "bench", "-"], r#"{"cases": []}"#);
    assert!(!empty.status.success());
    assert!(String::from_utf8_lossy(&empty.stderr).contains("empty"));
}
