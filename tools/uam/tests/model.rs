//! `uam model` run as a process, compared with the kinematics library.

use std::process::Command;
use uam_config::{Airframe, FromAirframe};
use uam_kinematics::{BodyPose, EulerInverseSettings, UamModel, evaluate};

fn uam(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_uam"))
        .args(args)
        .output()
        .unwrap()
}

fn close(a: &serde_json::Value, b: f64) {
    let a = a.as_f64().unwrap();
    assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
}

#[test]
fn model_matches_library() {
    let out = uam(&[
        "model",
        "--body",
        "1.0,-2.0,1.5,0.3",
        "--q",
        "0.0,0.4,-0.3,0.2",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();

    let a = Airframe::paper();
    let m = UamModel::from_airframe(&a);
    let q = [0.0, 0.4, -0.3, 0.2];
    let lo: Vec<f64> = a.arm.joints.iter().map(|j| j.limit_rad[0]).collect();
    let hi: Vec<f64> = a.arm.joints.iter().map(|j| j.limit_rad[1]).collect();
    let body = BodyPose::level([1.0, -2.0, 1.5], 0.3);
    let s = evaluate(&m, &body, &q, &lo, &hi, &EulerInverseSettings::default()).unwrap();

    let pose = v["ee_pose"].as_array().unwrap();
    assert_eq!(pose.len(), 6);
    for (x, y) in pose.iter().zip(s.ee.ee_pose) {
        close(x, y);
    }
    let jc = v["J_c"].as_array().unwrap();
    assert_eq!(jc.len(), 6);
    for (r, row) in jc.iter().enumerate() {
        let row = row.as_array().unwrap();
        assert_eq!(row.len(), 8);
        for (c, x) in row.iter().enumerate() {
            close(x, s.ee.j_c[(r, c)]);
        }
    }
    close(&v["sigma_L"], s.sigma_l);
    close(&v["sigma_G"], s.cog.sigma_g);
    let jl = v["J_L"].as_array().unwrap();
    let jg = v["J_G"].as_array().unwrap();
    assert_eq!((jl.len(), jg.len()), (8, 8));
    for i in 0..8 {
        close(&jl[i], s.j_l[i]);
        close(&jg[i], s.cog.j_g[i]);
    }
    for i in 0..3 {
        close(&v["cog_body_m"][i], s.cog.cog_body_m[i]);
    }
    // Joint 2 at 0.4 inside its limits, but q4 = 0.2 inside too: σ_L = 0.
    assert_eq!(s.sigma_l, 0.0);
    assert!(s.cog.sigma_g > 0.0);
}

#[test]
fn overrides_change_the_model() {
    let base = uam(&["model", "--body", "0,0,1,0", "--q", "0,0,0,0"]);
    let moved = uam(&[
        "model",
        "--set",
        "arm.mount_xyz_m=[0.1, 0.0, -0.05]",
        "--body",
        "0,0,1,0",
        "--q",
        "0,0,0,0",
    ]);
    assert!(base.status.success() && moved.status.success());
    let a: serde_json::Value = serde_json::from_slice(&base.stdout).unwrap();
    let b: serde_json::Value = serde_json::from_slice(&moved.stdout).unwrap();
    let dx = b["ee_pose"][0].as_f64().unwrap() - a["ee_pose"][0].as_f64().unwrap();
    assert!((dx - 0.1).abs() < 1e-12, "{dx}");
}

#[test]
fn bad_input_names_the_argument() {
    let cases: [(&[&str], &str); 4] = [
        (&["model", "--body", "0,0,1", "--q", "0,0,0,0"], "--body"),
        (&["model", "--body", "0,0,1,0", "--q", "0,0,0"], "--q"),
        (&["model", "--body", "0,x,1,0", "--q", "0,0,0,0"], "--body"),
        (&["model", "--body", "0,0,1,0", "--q", "0,0,nan,0"], "--q"),
    ];
    for (args, name) in cases {
        let out = uam(args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(name), "{args:?}: {err}");
        assert!(out.stdout.is_empty());
    }
    let out = uam(&["model", "--body", "-1,-2,1,-0.5", "--q", "0,-0.3,0,0"]);
    assert!(
        out.status.success(),
        "negative numbers: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}
