//! `uam model`: the UAM model at a configuration.
//!
//! ```text
//! uam model [--airframe FILE] [--set k=v] --body x,y,z,yaw --q q1,q2,q3,q4
//! ```
//!
//! Prints one JSON object on stdout:
//!
//! ```json
//! {"ee_pose": [x, y, z, roll, pitch, yaw],
//!  "J_c": [[...], ...],            // 6 × (4 + n), row-major
//!  "sigma_L": s, "J_L": [...],     // 4 + n entries
//!  "sigma_G": s, "J_G": [...],     // 4 + n entries
//!  "cog_body_m": [x, y, z]}
//! ```
//!
//! The body is level (roll = pitch = 0, as in planning); `J_c` is with
//! respect to `ξ_c = [Ṗ_b, ψ̇_b, q̇]`; `σ_L` uses the airframe's joint limits.

use anyhow::{Context, Result, bail};
use serde_json::json;
use std::path::PathBuf;
use uam_config::{Airframe, FromAirframe};
use uam_kinematics::{BodyPose, EulerInverseSettings, UamModel, evaluate};

/// Arguments of `uam model`.
#[derive(clap::Args, Debug)]
pub struct ModelArgs {
    /// Airframe file (default: the shipped paper airframe).
    #[arg(long, value_name = "FILE")]
    pub airframe: Option<PathBuf>,
    /// Override an airframe key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Body position (ENU, m) and yaw (rad): `x,y,z,yaw`.
    #[arg(long, value_name = "X,Y,Z,YAW", allow_hyphen_values = true)]
    pub body: String,
    /// Joint positions, rad, one per arm joint: `q1,q2,...`.
    #[arg(long, value_name = "Q1,Q2,...", allow_hyphen_values = true)]
    pub q: String,
}

/// Parses a comma-separated list of exactly `expected` finite numbers for
/// argument `arg`; the error names the argument and the broken entry.
pub fn parse_list(arg: &str, text: &str, expected: usize) -> Result<Vec<f64>> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != expected {
        bail!(
            "{arg}: expected {expected} comma-separated numbers, got {} (`{text}`)",
            parts.len()
        );
    }
    parts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let v: f64 = p
                .parse()
                .map_err(|_| anyhow::anyhow!("{arg}: entry {} `{p}` is not a number", i + 1))?;
            if !v.is_finite() {
                bail!("{arg}: entry {} `{p}` is not finite", i + 1);
            }
            Ok(v)
        })
        .collect()
}

/// The model's JSON at body `[x, y, z, yaw]` and joints `q`.
pub fn model_json(airframe: &Airframe, body: &[f64], q: &[f64]) -> Result<serde_json::Value> {
    let model = UamModel::from_airframe(airframe);
    let pose = BodyPose::level([body[0], body[1], body[2]], body[3]);
    let q_min: Vec<f64> = airframe.arm.joints.iter().map(|j| j.limit_rad[0]).collect();
    let q_max: Vec<f64> = airframe.arm.joints.iter().map(|j| j.limit_rad[1]).collect();
    let s = evaluate(
        &model,
        &pose,
        q,
        &q_min,
        &q_max,
        &EulerInverseSettings::default(),
    )
    .context("evaluating the model")?;
    let j_c: Vec<Vec<f64>> = (0..s.ee.j_c.nrows())
        .map(|r| s.ee.j_c.row(r).iter().copied().collect())
        .collect();
    Ok(json!({
        "ee_pose": s.ee.ee_pose,
        "J_c": j_c,
        "sigma_L": s.sigma_l,
        "J_L": s.j_l.iter().copied().collect::<Vec<f64>>(),
        "sigma_G": s.cog.sigma_g,
        "J_G": s.cog.j_g.iter().copied().collect::<Vec<f64>>(),
        "cog_body_m": s.cog.cog_body_m,
    }))
}

/// Prints the model.
pub fn run(a: ModelArgs) -> Result<()> {
    let airframe = match &a.airframe {
        Some(p) => Airframe::load(p, &a.set)?,
        None => Airframe::paper_with(&a.set)?,
    };
    let body = parse_list("--body", &a.body, 4)?;
    let q = parse_list("--q", &a.q, airframe.joint_count())?;
    let v = model_json(&airframe, &body, &q)?;
    println!("{}", serde_json::to_string(&v)?);
    Ok(())
}
