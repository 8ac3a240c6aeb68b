//! The full chain under the SITL load: the paper's grasp scenario run by
//! `uam sitl` (simulator, four services and the recorder as processes, at
//! real rates: speed 1, or 4 with `--quick`), and the latency of every hop
//! of mocap → estimator → planner → drivers from the sinks' traces, end to
//! end per sink.

use anyhow::{Context, Result, bail};
use std::path::Path;

use uam_record::{RunInfo, files};
use uam_report::report::{Latency, Report};
use uam_sitl::launcher::{Expect, SitlArgs, sitl};

/// One row of the chain table.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainRow {
    /// Hop (`estimator`, `simulator->estimator`, ...) or `end-to-end <sink>`.
    pub name: String,
    /// Its latency, µs.
    pub latency: Latency,
}

/// The order of the chain: transports and processing, source to sinks.
const ORDER: [&str; 9] = [
    "simulator",
    "simulator->estimator",
    "estimator",
    "estimator->planner",
    "planner",
    "planner->mavlink-bridge",
    "mavlink-bridge",
    "planner->arm-driver",
    "arm-driver",
];

/// The rows of a SITL report, in chain order (hops not in [`ORDER`] last).
pub fn rows(r: &Report) -> Vec<ChainRow> {
    let mut out: Vec<ChainRow> = ORDER
        .iter()
        .filter_map(|h| {
            r.latency_us.get(*h).map(|l| ChainRow {
                name: (*h).to_string(),
                latency: *l,
            })
        })
        .collect();
    for (h, l) in &r.latency_us {
        if !ORDER.contains(&h.as_str()) {
            out.push(ChainRow {
                name: h.clone(),
                latency: *l,
            });
        }
    }
    for (sink, l) in &r.end_to_end_by_sink_us {
        out.push(ChainRow {
            name: format!("end-to-end {sink}"),
            latency: *l,
        });
    }
    out.push(ChainRow {
        name: "end-to-end (all sinks)".into(),
        latency: r.end_to_end_us,
    });
    out
}

/// Runs the scenario into `dir` and returns its report and run information.
pub fn run_in(dir: &Path, quick: bool) -> Result<(Report, RunInfo)> {
    let args = SitlArgs {
        airframe: None,
        scenario: None,
        speed: if quick { 4.0 } else { 1.0 },
        out: Some(dir.to_path_buf()),
        mode: None,
        set: Vec::new(),
        quiet: true,
        expect: Expect::Any,
        mocap: Default::default(),
        gcs: None,
        faults: Vec::new(),
    };
    sitl(args).context("the SITL run of the chain benchmark")?;
    let read = |name: &str| -> Result<String> {
        std::fs::read_to_string(dir.join(name))
            .with_context(|| format!("reading {}", dir.join(name).display()))
    };
    let report: Report = serde_json::from_str(&read(files::REPORT)?)?;
    let info: RunInfo = serde_json::from_str(&read(files::RUN)?)?;
    if !info.ended.completed() {
        bail!("the SITL run ended early: {}", info.ended);
    }
    Ok((report, info))
}

/// Runs the chain benchmark in a scratch folder (removed afterwards).
pub fn run(quick: bool) -> Result<(Vec<ChainRow>, Report)> {
    let dir = std::env::temp_dir().join(format!("uam-bench-chain-{}", std::process::id()));
    let res = run_in(&dir, quick);
    let _ = std::fs::remove_dir_all(&dir);
    let (report, _) = res?;
    Ok((rows(&report), report))
}

/// The chain table.
pub fn table(rows: &[ChainRow], r: &Report) -> String {
    let mut s = format!(
        "{:<26} {:>9} {:>9} {:>9} {:>9} {:>7}\n",
        "hop", "p50", "p99", "p99.9", "max", "count"
    );
    for row in rows {
        let l = &row.latency;
        s.push_str(&format!(
            "{:<26} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>7}\n",
            row.name, l.p50, l.p99, l.p999, l.max, l.count
        ));
    }
    s.push_str(&format!(
        "speed {}x, {} messages lost, HQP solve p50 {:.1} µs p99 {:.1} µs, grasped {}",
        r.speed, r.messages_lost, r.hqp_solve_us.p50, r.hqp_solve_us.p99, r.grasped
    ));
    s
}

/// The chain table as CSV.
pub fn csv(rows: &[ChainRow]) -> String {
    let mut s = String::from("hop,p50_us,p99_us,p999_us,max_us,count\n");
    for row in rows {
        let l = &row.latency;
        s.push_str(&format!(
            "{},{:.3},{:.3},{:.3},{:.3},{}\n",
            row.name, l.p50, l.p99, l.p999, l.max, l.count
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lat(p50: f64) -> Latency {
        Latency {
            p50,
            p99: 2.0 * p50,
            p999: 3.0 * p50,
            max: 4.0 * p50,
            count: 10,
        }
    }

    #[test]
    fn rows_follow_the_chain_and_end_with_end_to_end() {
        let mut r = Report::default();
        for (i, h) in ["arm-driver", "estimator", "simulator->estimator", "extra"]
            .iter()
            .enumerate()
        {
            r.latency_us.insert((*h).into(), lat(i as f64 + 1.0));
        }
        r.end_to_end_by_sink_us
            .insert("arm-driver".into(), lat(9.0));
        r.end_to_end_us = lat(8.0);
        let names: Vec<String> = rows(&r).into_iter().map(|x| x.name).collect();
        assert_eq!(
            names,
            [
                "simulator->estimator",
                "estimator",
                "arm-driver",
                "extra",
                "end-to-end arm-driver",
                "end-to-end (all sinks)"
            ]
        );
        let c = csv(&rows(&r));
        assert!(c.starts_with("hop,p50_us"));
        assert!(c.contains("\nestimator,2.000,4.000,6.000,8.000,10\n"));
        assert!(table(&rows(&r), &r).contains("end-to-end (all sinks)"));
    }
}
