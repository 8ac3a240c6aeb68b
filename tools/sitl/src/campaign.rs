//! `uam faults`: the fault campaign. One SITL run per row, each with its
//! faults; a table with one row per fault, and the same numbers as CSV and
//! JSON in the campaign's folder.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use uam_faults::FaultSpec;
use uam_report::faults::{self as outcome, CampaignRow};
use uam_report::report::Report;

use crate::launcher::{Expect, SitlArgs, sitl};

/// Arguments of `uam faults`.
#[derive(clap::Args, Debug, Clone)]
pub struct FaultsArgs {
    /// Sim seconds per wall second of each run.
    #[arg(long, env = "UAM_SITL_SPEED", default_value_t = 5.0)]
    pub speed: f64,
    /// Campaign folder (default: a fresh folder under runs/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Run only the rows with a fault whose spec contains this text
    /// (repeatable; e.g. `--only kill:planner --only pilot`).
    #[arg(long, value_name = "TEXT")]
    pub only: Vec<String>,
    /// Airframe file (default: the shipped paper airframe).
    #[arg(long, value_name = "FILE")]
    pub airframe: Option<PathBuf>,
    /// Scenario file (default: the shipped grasp-moving-target scenario).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
}

/// The campaign's runs, each a list of fault specs: kill and term (an
/// external SIGTERM, restarted by `Restart=always` after `RestartSec=`) of
/// each service during the approach (14 s), a `systemctl restart` of the
/// planner and of the arm driver there (started again at once, sooner than
/// the hold window), kill of the planner and of the arm
/// driver after the grasp (25 s), the bridge stopped for 2 s, a 0.5 s body
/// mocap dropout, a silent servo for 1 s, a servo reboot, a 3 s MAVLink
/// cut, and a pilot override at 14 s with the pilot switching back at 20 s.
pub fn rows() -> Vec<Vec<FaultSpec>> {
    let mut specs: Vec<Vec<String>> = Vec::new();
    for kind in ["kill", "term"] {
        for s in uam_faults::Service::ALL {
            specs.push(vec![format!("{kind}:{s}@14")]);
        }
    }
    for s in [
        "restart:planner@14",
        "restart:arm-driver@14",
        "kill:planner@25",
        "kill:arm-driver@25",
        "stop:mavlink-bridge@14+2",
        "mocap-dropout:body@14+0.5",
        "servo-silent:q2@14+1",
        "servo-reboot:q2@14",
        "mavlink-cut@14+3",
    ] {
        specs.push(vec![s.to_string()]);
    }
    specs.push(vec!["pilot-override@14".into(), "pilot-offboard@20".into()]);
    specs
        .into_iter()
        .map(|row| {
            row.iter()
                .map(|s| s.parse().expect("the campaign's specs parse"))
                .collect()
        })
        .collect()
}

fn folder_name(i: usize, row: &[FaultSpec]) -> String {
    let text: String = row[0]
        .to_string()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{:02}-{text}", i + 1)
}

/// Runs the campaign; `Ok(true)` when every goal of every row passed.
pub fn run(a: FaultsArgs) -> Result<bool> {
    let all = rows();
    let chosen: Vec<(usize, Vec<FaultSpec>)> = all
        .into_iter()
        .enumerate()
        .filter(|(_, row)| {
            a.only.is_empty()
                || row
                    .iter()
                    .any(|f| a.only.iter().any(|o| f.to_string().contains(o.as_str())))
        })
        .collect();
    if chosen.is_empty() {
        anyhow::bail!("--only {}: no campaign row matches", a.only.join(", "));
    }
    let out = a.out.clone().unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        PathBuf::from("runs").join(format!("faults-{secs}"))
    });
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    crate::say!(
        "uam faults: {} runs at {}x into {}",
        chosen.len(),
        a.speed,
        out.display()
    );
    let started = Instant::now();
    let mut reports: Vec<Report> = Vec::new();
    for (k, (i, row)) in chosen.iter().enumerate() {
        let label: Vec<String> = row.iter().map(|f| f.to_string()).collect();
        crate::say_part!("[{:2}/{}] {:<40} ", k + 1, chosen.len(), label.join(" "));
        let _ = std::io::stdout().flush();
        let t = Instant::now();
        let dir = out.join(folder_name(*i, row));
        let args = SitlArgs {
            airframe: a.airframe.clone(),
            scenario: a.scenario.clone(),
            speed: a.speed,
            expect: Expect::Any,
            out: Some(dir.clone()),
            mode: None,
            set: Vec::new(),
            quiet: true,
            mocap: Default::default(),
            gcs: None,
            faults: row.clone(),
            vehicles: 1,
            link_cuts: Vec::new(),
            zenoh_bridge: false,
        };
        // A run that ends early (a process its policy gives up on) still
        // leaves its report: the row shows what it reached.
        if let Err(e) = sitl(args) {
            crate::say_part!(
                "(ended early: {}) ",
                format!("{e:#}").lines().next().unwrap_or("")
            );
        }
        let path = dir.join(uam_record::files::REPORT);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let r: Report =
            serde_json::from_str(&text).with_context(|| format!("reading {}", path.display()))?;
        let rows = outcome::rows_of(&r);
        let fails = rows.iter().filter(|r| r.failed()).count();
        crate::say!(
            "grasped {:<5} restarts {:<2} unsafe {:<2} {} ({:.0} s)",
            r.grasped,
            r.restarts.values().sum::<u32>(),
            r.unsafe_commands.count,
            if fails == 0 { "ok" } else { "GOAL NOT MET" },
            t.elapsed().as_secs_f64()
        );
        reports.push(r);
    }
    let rows: Vec<CampaignRow> = outcome::campaign(&reports);
    let table = outcome::table(&rows);
    crate::say!("\n{table}");
    std::fs::write(out.join("campaign.txt"), &table)?;
    outcome::write_csv(&rows, std::fs::File::create(out.join("campaign.csv"))?)?;
    outcome::write_json(&rows, std::fs::File::create(out.join("campaign.json"))?)?;
    let ok = !rows.iter().any(|r| r.failed());
    crate::say!(
        "uam faults: {} rows, {} with a goal not met, in {:.0} s; table, CSV and JSON in {}",
        rows.len(),
        rows.iter().filter(|r| r.failed()).count(),
        started.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(ok)
}
