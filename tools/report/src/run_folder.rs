//! A run folder read back: its configuration and run information, and the
//! report, plots, hop lines and trace events regenerated from its recording.

use crate::outputs;
use crate::report::Report;
use anyhow::Context;
use std::path::Path;
use uam_config::{Airframe, Scenario};
use uam_record::{RunInfo, files, mcap};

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

/// What [`regenerate`] read and wrote.
#[derive(Debug, Clone)]
pub struct Regenerated {
    /// The run information of `run.json`.
    pub info: RunInfo,
    /// Number of messages in the recording.
    pub messages: usize,
    /// The regenerated report.
    pub report: Report,
}

/// Regenerates the report, hop lines, trace events and plots of the run
/// folder `dir` from its recording and configuration.
pub fn regenerate(dir: &Path) -> anyhow::Result<Regenerated> {
    let (info, airframe, scenario) = load_run(dir)?;
    let rec = mcap::read_mcap(&dir.join(files::RECORDING))?;
    let report = outputs::write_derived(dir, &rec, &airframe, &scenario, &info)?;
    Ok(Regenerated {
        info,
        messages: rec.len(),
        report,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use uam_record::synthetic;

    #[test]
    fn regenerates_a_run_folder_from_its_recording() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let info = synthetic::run_info("hard-limits", 8.0);
        std::fs::write(d.join(files::RUN), serde_json::to_string(&info).unwrap()).unwrap();
        std::fs::write(d.join(files::AIRFRAME), uam_config::PAPER_AIRFRAME_TOML).unwrap();
        std::fs::write(d.join(files::SCENARIO), uam_config::PAPER_SCENARIO_TOML).unwrap();
        mcap::write_mcap(&synthetic::recording(), &d.join(files::RECORDING)).unwrap();
        regenerate(d).unwrap();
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
        let err = regenerate(dir.path()).unwrap_err();
        assert!(format!("{err:#}").contains("run.json"), "{err:#}");
    }
}
