//! `uam report RUN_DIR`: regenerates a run folder's report, plots, hop
//! lines and trace events from its recording and configuration.

use crate::sitl::{RunInfo, files, mcap, outputs};
use anyhow::Context;
use std::path::{Path, PathBuf};
use uam_config::{Airframe, Scenario};

/// Arguments of `uam report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// The run folder (holds run.json, airframe.toml, scenario.toml, recording.mcap).
    pub run_dir: PathBuf,
}

fn read_text(dir: &Path, name: &str) -> anyhow::Result<(String, String)> {
    let path = dir.join(name);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    Ok((text, path.display().to_string()))
}

/// The configuration and run information of a run folder.
pub fn load_run(dir: &Path) -> anyhow::Result<(RunInfo, Airframe, Scenario)> {
    let (text, file) = read_text(dir, files::RUN)?;
    let info: RunInfo = serde_json::from_str(&text).with_context(|| format!("parsing {file}"))?;
    let (text, file) = read_text(dir, files::AIRFRAME)?;
    let airframe = Airframe::from_toml(&text, &file, &[])?;
    let (text, file) = read_text(dir, files::SCENARIO)?;
    let scenario = Scenario::from_toml(&text, &file, &[], Some(&airframe))?;
    Ok((info, airframe, scenario))
}

/// Runs `uam report`.
pub fn run(args: ReportArgs) -> anyhow::Result<()> {
    let dir = &args.run_dir;
    let (info, airframe, scenario) = load_run(dir)?;
    let rec = mcap::read_mcap(&dir.join(files::RECORDING))?;
    let report = outputs::write_derived(dir, &rec, &airframe, &scenario, &info)?;
    println!(
        "{}: {} messages, ended: {}, sim time {:.1} s",
        dir.display(),
        rec.len(),
        info.ended,
        info.sim_time_s
    );
    println!("{}", outputs::summary(&report));
    println!(
        "wrote {}, {}, {}, {}/",
        files::REPORT,
        files::HOPS,
        files::TRACE,
        files::PLOTS
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sitl::{report::Report, synthetic};

    #[test]
    fn regenerates_a_run_folder_from_its_recording() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let info = RunInfo {
            mode: "hard-limits".into(),
            speed: 8.0,
            ipc_prefix: "x".into(),
            started_unix_s: 1.0,
            sim_time_s: 20.0,
            ended: "completed".into(),
        };
        std::fs::write(d.join(files::RUN), serde_json::to_string(&info).unwrap()).unwrap();
        std::fs::write(d.join(files::AIRFRAME), uam_config::PAPER_AIRFRAME_TOML).unwrap();
        std::fs::write(d.join(files::SCENARIO), uam_config::PAPER_SCENARIO_TOML).unwrap();
        mcap::write_mcap(&synthetic::recording(), &d.join(files::RECORDING)).unwrap();
        run(ReportArgs { run_dir: d.into() }).unwrap();
        let r: Report =
            serde_json::from_slice(&std::fs::read(d.join(files::REPORT)).unwrap()).unwrap();
        assert!(r.grasped);
        assert_eq!((r.mode.as_str(), r.speed), ("hard-limits", 8.0));
        assert!(d.join(files::HOPS).is_file());
        let trace: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join(files::TRACE)).unwrap()).unwrap();
        assert!(!trace["traceEvents"].as_array().unwrap().is_empty());
        assert_eq!(std::fs::read_dir(d.join(files::PLOTS)).unwrap().count(), 5);
    }

    #[test]
    fn a_missing_file_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let err = run(ReportArgs {
            run_dir: dir.path().into(),
        })
        .unwrap_err();
        assert!(format!("{err:#}").contains("run.json"), "{err:#}");
    }
}
