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

/// Runs the scenario into `dir` with airframe overrides `set` and returns
/// its report and run information.
pub fn run_in(dir: &Path, quick: bool, set: &[String]) -> Result<(Report, RunInfo)> {
    let args = SitlArgs {
        airframe: None,
        scenario: None,
        speed: if quick { 4.0 } else { 1.0 },
        out: Some(dir.to_path_buf()),
        mode: None,
        set: set.to_vec(),
        quiet: true,
        expect: Expect::Any,
        mocap: Default::default(),
        gcs: None,
        faults: Vec::new(),
        vehicles: 1,
        link_cuts: Vec::new(),
        zenoh_bridge: false,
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

/// Runs the scenario once with `set` in a scratch folder (removed afterwards).
pub fn run_with(quick: bool, set: &[String]) -> Result<Report> {
    let dir = std::env::temp_dir().join(format!(
        "uam-bench-chain-{}-{}",
        std::process::id(),
        set.join("_").replace(['/', '='], "-")
    ));
    let res = run_in(&dir, quick, set);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(res?.0)
}

/// Runs the chain benchmark in a scratch folder (removed afterwards).
pub fn run(quick: bool) -> Result<(Vec<ChainRow>, Report)> {
    let report = run_with(quick, &[])?;
    Ok((rows(&report), report))
}

/// One run of the sweep: the settings it changes from the airframe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepCase {
    /// `rates.mocap_hz`.
    pub mocap_hz: f64,
    /// `runtime.spin_us`.
    pub spin_us: u32,
    /// `runtime.rt_priority` (needs root or `CAP_SYS_NICE`).
    pub rt_priority: u8,
    /// `runtime.cpus` (the control path's CPUs; empty: any).
    pub cpus: &'static [u16],
}

const fn case(mocap_hz: f64, spin_us: u32, rt_priority: u8, cpus: &'static [u16]) -> SweepCase {
    SweepCase {
        mocap_hz,
        spin_us,
        rt_priority,
        cpus,
    }
}

/// The runs of the sweep: the mocap rate, then the wait strategy, then
/// real-time scheduling and CPU affinity at 120 Hz.
pub const SWEEP: [SweepCase; 9] = [
    case(120.0, 0, 0, &[]),
    case(250.0, 0, 0, &[]),
    case(500.0, 0, 0, &[]),
    case(1000.0, 0, 0, &[]),
    case(120.0, 50, 0, &[]),
    case(120.0, 200, 0, &[]),
    case(120.0, 0, 0, &[1]),
    case(120.0, 0, 10, &[]),
    case(120.0, 0, 10, &[1]),
];

impl SweepCase {
    /// The `--set` overrides of this run.
    pub fn sets(&self) -> Vec<String> {
        let cpus: Vec<String> = self.cpus.iter().map(u16::to_string).collect();
        vec![
            format!("rates.mocap_hz={}", self.mocap_hz),
            format!("runtime.spin_us={}", self.spin_us),
            format!("runtime.rt_priority={}", self.rt_priority),
            format!("runtime.cpus=[{}]", cpus.join(", ")),
        ]
    }

    /// Why this machine cannot run the case, if it cannot.
    pub fn unavailable(&self) -> Option<&'static str> {
        let root = std::fs::metadata("/proc/self")
            .map(|m| std::os::unix::fs::MetadataExt::uid(&m) == 0)
            .unwrap_or(false);
        let ncpu = std::thread::available_parallelism().map_or(1, |n| n.get());
        if self.rt_priority > 0 && !root {
            Some("runtime.rt_priority needs root")
        } else if !self.cpus.is_empty()
            && (self.cpus.len() >= ncpu || self.cpus.iter().any(|&c| usize::from(c) >= ncpu))
        {
            Some("runtime.cpus needs a CPU left for the simulator")
        } else {
            None
        }
    }

    /// `cpus` as the table prints it (`any`, `1`, `1;2`).
    pub fn cpus_label(&self) -> String {
        cpus_label(self.cpus)
    }
}

fn cpus_label(cpus: &[u16]) -> String {
    if cpus.is_empty() {
        "any".into()
    } else {
        cpus.iter()
            .map(u16::to_string)
            .collect::<Vec<_>>()
            .join(";")
    }
}

/// One run of the sweep: latency and CPU at a mocap rate and wait strategy.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// Mocap rate, Hz.
    pub mocap_hz: f64,
    /// `runtime.spin_us`.
    pub spin_us: u32,
    /// `runtime.rt_priority`.
    pub rt_priority: u8,
    /// `runtime.cpus`.
    pub cpus: Vec<u16>,
    /// Mocap sample to servo goals on the bus, µs.
    pub to_bus: Latency,
    /// Mocap sample to MAVLink setpoint on the wire, µs.
    pub to_wire: Latency,
    /// The planner's processing, µs.
    pub planner: Latency,
    /// The stack's services, % of one core.
    pub cpu_stack: f64,
    /// Every process (simulator and launcher too), % of one core.
    pub cpu_all: f64,
    /// Per process, % of one core.
    pub cpu: std::collections::BTreeMap<String, f64>,
    /// The run grasped.
    pub grasped: bool,
}

/// The sweep row of a report of case `c`.
pub fn sweep_row(c: &SweepCase, r: &Report) -> SweepRow {
    let sink = |s: &str| r.end_to_end_by_sink_us.get(s).copied().unwrap_or_default();
    SweepRow {
        mocap_hz: c.mocap_hz,
        spin_us: c.spin_us,
        rt_priority: c.rt_priority,
        cpus: c.cpus.to_vec(),
        to_bus: sink("arm-driver"),
        to_wire: sink("mavlink-bridge"),
        planner: r.latency_us.get("planner").copied().unwrap_or_default(),
        cpu_stack: r.cpu_percent_stack,
        cpu_all: r.cpu_percent_all,
        cpu: r.cpu_percent.clone(),
        grasped: r.grasped,
    }
}

/// Runs every configuration of [`SWEEP`] this machine can, printing
/// progress (and which it skips, and why).
pub fn sweep(quick: bool) -> Result<Vec<SweepRow>> {
    let mut out = Vec::new();
    for (i, c) in SWEEP.iter().enumerate() {
        let what = format!(
            "mocap {} Hz, runtime.spin_us {}, runtime.rt_priority {}, runtime.cpus {}",
            c.mocap_hz,
            c.spin_us,
            c.rt_priority,
            c.cpus_label()
        );
        if let Some(why) = c.unavailable() {
            println!("  run {}/{}: {what}: skipped, {why}", i + 1, SWEEP.len());
            continue;
        }
        println!("  run {}/{}: {what}", i + 1, SWEEP.len());
        let r = run_with(quick, &c.sets())?;
        out.push(sweep_row(c, &r));
    }
    Ok(out)
}

/// The sweep table.
pub fn sweep_table(rows: &[SweepRow]) -> String {
    let mut s = format!(
        "{:>6} {:>5} {:>3} {:>4} | {:>8} {:>8} | {:>8} {:>8} | {:>8} {:>8} | {:>6} {:>6} {:>5} {:>5} {:>5} {:>5} {:>5}\n",
        "mocap",
        "spin",
        "rt",
        "cpus",
        "bus p50",
        "bus p99",
        "wire p50",
        "wire p99",
        "plan p50",
        "plan p99",
        "stack%",
        "all%",
        "est",
        "plan",
        "arm",
        "mav",
        "sim"
    );
    let pct = |r: &SweepRow, n: &str| r.cpu.get(n).copied().unwrap_or(0.0);
    for r in rows {
        s.push_str(&format!(
            "{:>6} {:>5} {:>3} {:>4} | {:>8.0} {:>8.0} | {:>8.0} {:>8.0} | {:>8.1} {:>8.1} | {:>6.1} {:>6.1} {:>5.1} {:>5.1} {:>5.1} {:>5.1} {:>5.1}{}\n",
            r.mocap_hz,
            r.spin_us,
            r.rt_priority,
            cpus_label(&r.cpus),
            r.to_bus.p50,
            r.to_bus.p99,
            r.to_wire.p50,
            r.to_wire.p99,
            r.planner.p50,
            r.planner.p99,
            r.cpu_stack,
            r.cpu_all,
            pct(r, "uam-estimator"),
            pct(r, "uam-planner"),
            pct(r, "uam-arm-driver"),
            pct(r, "uam-mavlink-bridge"),
            pct(r, "uam-simulator"),
            if r.grasped { "" } else { "  (no grasp)" }
        ));
    }
    s.push_str("latency µs from the mocap sample (bus: servo goals written, wire: MAVLink setpoint sent); CPU % of one core over the steady window");
    s
}

/// The sweep as CSV.
pub fn sweep_csv(rows: &[SweepRow]) -> String {
    let mut s = String::from(
        "mocap_hz,spin_us,rt_priority,cpus,bus_p50_us,bus_p99_us,bus_p999_us,wire_p50_us,wire_p99_us,wire_p999_us,planner_p50_us,planner_p99_us,cpu_stack_pct,cpu_all_pct,cpu_estimator_pct,cpu_planner_pct,cpu_arm_driver_pct,cpu_mavlink_bridge_pct,cpu_simulator_pct,grasped\n",
    );
    let pct = |r: &SweepRow, n: &str| r.cpu.get(n).copied().unwrap_or(0.0);
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2},{:.2},{}\n",
            r.mocap_hz,
            r.spin_us,
            r.rt_priority,
            cpus_label(&r.cpus),
            r.to_bus.p50,
            r.to_bus.p99,
            r.to_bus.p999,
            r.to_wire.p50,
            r.to_wire.p99,
            r.to_wire.p999,
            r.planner.p50,
            r.planner.p99,
            r.cpu_stack,
            r.cpu_all,
            pct(r, "uam-estimator"),
            pct(r, "uam-planner"),
            pct(r, "uam-arm-driver"),
            pct(r, "uam-mavlink-bridge"),
            pct(r, "uam-simulator"),
            r.grasped
        ));
    }
    s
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

    #[test]
    fn a_sweep_row_takes_both_sinks_the_planner_and_the_cpu() {
        let mut r = Report::default();
        r.end_to_end_by_sink_us
            .insert("arm-driver".into(), lat(400.0));
        r.end_to_end_by_sink_us
            .insert("mavlink-bridge".into(), lat(300.0));
        r.latency_us.insert("planner".into(), lat(40.0));
        r.cpu_percent.insert("uam-planner".into(), 1.5);
        r.cpu_percent_stack = 4.0;
        r.cpu_percent_all = 9.0;
        r.grasped = true;
        let row = sweep_row(&case(250.0, 50, 10, &[1]), &r);
        assert_eq!(row.to_bus.p50, 400.0);
        assert_eq!(row.to_wire.p99, 600.0);
        assert_eq!(row.planner.p50, 40.0);
        let c = sweep_csv(std::slice::from_ref(&row));
        assert!(
            c.lines().nth(1).unwrap().starts_with(
                "250,50,10,1,400.0,800.0,1200.0,300.0,600.0,900.0,40.00,80.00,4.00,9.00,0.00,1.50,"
            ),
            "{c}"
        );
        assert!(sweep_table(&[row]).contains("   250    50  10    1 |"));
    }

    #[test]
    fn a_sweep_case_sets_every_key_it_varies() {
        let c = case(120.0, 0, 10, &[1]);
        assert_eq!(
            c.sets(),
            [
                "rates.mocap_hz=120",
                "runtime.spin_us=0",
                "runtime.rt_priority=10",
                "runtime.cpus=[1]"
            ]
        );
        assert_eq!(case(120.0, 0, 0, &[]).sets()[3], "runtime.cpus=[]");
        assert_eq!(case(1.0, 0, 0, &[]).cpus_label(), "any");
        assert_eq!(case(1.0, 0, 0, &[1, 3]).cpus_label(), "1;3");
        // More CPUs than this machine has are never run.
        assert!(case(120.0, 0, 0, &[4095]).unavailable().is_some());
    }
}
