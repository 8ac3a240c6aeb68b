//! `uam report RUN_DIR`: regenerates a run folder's report, plots, hop
//! lines and trace events from its recording and configuration.

use std::path::PathBuf;
use uam_record::files;
use uam_report::{outputs, run_folder};

/// Arguments of `uam report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// The run folder (holds run.json, airframe.toml, scenario.toml, recording.mcap).
    pub run_dir: PathBuf,
}

/// Runs `uam report`.
pub fn run(args: ReportArgs) -> anyhow::Result<()> {
    let dir = &args.run_dir;
    let r = run_folder::regenerate(dir)?;
    println!(
        "{}: {} messages, ended: {}, sim time {:.1} s",
        dir.display(),
        r.messages,
        r.info.ended,
        r.info.sim_time_s
    );
    println!("{}", outputs::summary(&r.report));
    println!(
        "wrote {}, {}, {}, {}/",
        files::REPORT,
        files::HOPS,
        files::TRACE,
        files::PLOTS
    );
    Ok(())
}
