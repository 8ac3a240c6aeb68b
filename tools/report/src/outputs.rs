//! Writing a run folder's derived files: the same code at the end of
//! `uam sitl` and in `uam report`.

use crate::plots;
use crate::report::{self, Report};
use anyhow::Context;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use uam_config::{Airframe, Scenario};
use uam_record::recording::Recording;
use uam_record::{RunInfo, files, mcap};

/// Writes `recording.mcap` and then everything [`write_derived`] writes.
pub fn write_outputs(
    dir: &Path,
    rec: &Recording,
    airframe: &Airframe,
    scenario: &Scenario,
    info: &RunInfo,
) -> anyhow::Result<Report> {
    mcap::write_mcap(rec, &dir.join(files::RECORDING))?;
    write_derived(dir, rec, airframe, scenario, info)
}

/// Writes the files derived from a recording: `report.json` (pretty),
/// `hops.jsonl`, `trace.json` (Chrome trace events) and `plots/*.png`;
/// returns the report.
pub fn write_derived(
    dir: &Path,
    rec: &Recording,
    airframe: &Airframe,
    scenario: &Scenario,
    info: &RunInfo,
) -> anyhow::Result<Report> {
    let report = report::compute(rec, airframe, scenario, info);
    let path = dir.join(files::REPORT);
    let mut text = serde_json::to_string_pretty(&report)?;
    text.push('\n');
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;

    let hops: Vec<uam_msgs::HopTrace> = rec.hops.iter().map(|r| r.msg).collect();
    write_hops(&dir.join(files::HOPS), &hops)?;
    let path = dir.join(files::TRACE);
    let trace = serde_json::to_vec(&uam_record::hops::chrome_trace(&hops))?;
    std::fs::write(&path, trace).with_context(|| format!("writing {}", path.display()))?;

    let plots_dir = dir.join(files::PLOTS);
    std::fs::create_dir_all(&plots_dir)
        .with_context(|| format!("creating {}", plots_dir.display()))?;
    let label = plots::RunLabel::of(dir, info, scenario);
    plots::plot_all(rec, airframe, scenario, &label, &plots_dir)?;
    Ok(report)
}

/// Writes every hop trace as one JSON object per line.
fn write_hops(path: &PathBuf, hops: &[uam_msgs::HopTrace]) -> anyhow::Result<()> {
    let f = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = BufWriter::new(f);
    for h in hops {
        serde_json::to_writer(&mut w, h)?;
        w.write_all(b"\n")?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))
}

/// A few lines that say how a run went.
pub fn summary(r: &Report) -> String {
    let opt = |v: Option<f64>, scale: f64, unit: &str| {
        v.map_or_else(|| "-".to_string(), |x| format!("{:.3} {unit}", x * scale))
    };
    let e2e = &r.end_to_end_us;
    let mut text = format!(
        "grasped: {}  at {}  EE error {}\n\
         bound violations: {}  chatter flips: {}  joint-limit excess: {:.4} rad\n\
         CoG shift at motion start: {}\n\
         HQP solve: p50 {:.0} µs  p99 {:.0} µs  max {:.0} µs\n\
         end to end: p50 {:.0} µs  p99 {:.0} µs  max {:.0} µs  ({} samples)\n\
         messages lost: {}  mode: {}  speed: {}",
        if r.grasped { "yes" } else { "no" },
        opt(r.grasp_time_s, 1.0, "s"),
        opt(r.ee_error_at_grasp_m, 100.0, "cm"),
        r.velocity_bound_violations,
        r.chatter_flips,
        r.joint_limit_max_excess_rad,
        opt(r.cog_shift_at_motion_start_m, 1000.0, "mm"),
        r.hqp_solve_us.p50,
        r.hqp_solve_us.p99,
        r.hqp_solve_us.max,
        e2e.p50,
        e2e.p99,
        e2e.max,
        e2e.count,
        r.messages_lost,
        r.mode,
        r.speed,
    );
    if !r.faults.is_empty() || r.unsafe_commands.count > 0 {
        text.push_str(&format!(
            "\nfaults: {}  unsafe commands: {}  re-engaged without the pilot: {}  object dropped: {}",
            r.faults.len(),
            r.unsafe_commands.count,
            if r.reengaged_without_pilot { "yes" } else { "no" },
            if r.object_dropped { "yes" } else { "no" },
        ));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use uam_record::synthetic;

    fn hops_of(rec: &Recording) -> Vec<uam_msgs::HopTrace> {
        rec.hops.iter().map(|r| r.msg).collect()
    }

    #[test]
    fn writes_every_file_of_a_run_folder() {
        let dir = tempfile::tempdir().unwrap();
        let rec = synthetic::recording();
        let a = Airframe::paper();
        let s = Scenario::paper(Some(&a)).unwrap();
        let info = synthetic::run_info("paper", 4.0);
        let report = write_outputs(dir.path(), &rec, &a, &s, &info).unwrap();
        let read: Report =
            serde_json::from_slice(&std::fs::read(dir.path().join(files::REPORT)).unwrap())
                .unwrap();
        assert_eq!(read, report);
        let hops = std::fs::read_to_string(dir.path().join(files::HOPS)).unwrap();
        assert_eq!(hops.lines().count(), rec.hops.len());
        let first: uam_msgs::HopTrace = serde_json::from_str(hops.lines().next().unwrap()).unwrap();
        assert_eq!(first, rec.hops[0].msg);
        let trace: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join(files::TRACE)).unwrap()).unwrap();
        assert_eq!(trace, uam_record::hops::chrome_trace(&hops_of(&rec)));
        let back = mcap::read_mcap(&dir.path().join(files::RECORDING)).unwrap();
        assert_eq!(back.len(), rec.len());
        assert_eq!(
            std::fs::read_dir(dir.path().join(files::PLOTS))
                .unwrap()
                .count(),
            5
        );
        let text = summary(&report);
        assert!(text.contains("grasped: yes"), "{text}");
        assert!(text.contains("1.100 cm"), "{text}");
        assert!(
            !text.contains("unsafe commands"),
            "no fault line without faults: {text}"
        );
    }

    #[test]
    fn the_summary_names_the_unsafe_commands_of_a_run() {
        let mut r = Report::default();
        r.unsafe_commands.count = 2;
        r.object_dropped = true;
        let text = summary(&r);
        let last = text.lines().last().unwrap_or_default();
        assert!(last.contains("unsafe commands: 2"), "{text}");
        assert!(last.contains("object dropped: yes"), "{text}");
    }
}
