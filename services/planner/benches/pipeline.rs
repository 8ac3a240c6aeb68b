//! The estimator and planner processes under 120 Hz mocap for 10 s:
//! processing time per message of each service and the hop latencies (from
//! the traces the references carry), and the CPU time of each process
//! (`/proc/<pid>/stat`). Needs the estimator built into the same target
//! directory (`cargo build --release -p uam-estimator`).

#[path = "../tests/support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use uam_msgs::{NodeId, topics};
use uam_runtime::Ipc;

use support::{Sources, binaries, cpu_seconds, spawn, unique_prefix};

fn hist() -> Histogram<u64> {
    match Histogram::new_with_bounds(1, 10_000_000_000, 3) {
        Ok(h) => h,
        Err(e) => panic!("histogram: {e}"),
    }
}

fn row(name: &str, h: &Histogram<u64>) {
    println!(
        "{:<34} {:>9.1} {:>9.1} {:>9.1} {:>8}",
        name,
        h.value_at_quantile(0.5) as f64 / 1e3,
        h.value_at_quantile(0.99) as f64 / 1e3,
        h.max() as f64 / 1e3,
        h.len()
    );
}

fn main() {
    // `cargo bench` passes `--bench`; nothing to configure.
    let (planner_bin, estimator_bin) = binaries(env!("CARGO_BIN_EXE_uam-planner"));
    let p = unique_prefix("bench");
    let ipc = Ipc::new("uam-bench-harness", &p).expect("ipc");
    let refs = ipc.subscriber(&topics::PLAN_JOINT_VELOCITY).expect("sub");
    let mut src = Sources::new(&ipc);
    let est = spawn(&estimator_bin, &p, &[]);
    let planner = spawn(&planner_bin, &p, &["--no-autopilot-gate"]);

    let period = Duration::from_nanos(1_000_000_000 / 120);
    // Warm up until references flow.
    let start = Instant::now();
    let mut next = Instant::now();
    loop {
        src.tick();
        if refs.latest().is_some() {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no references");
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    let cpu0 = (cpu_seconds(est.id()), cpu_seconds(planner.id()));
    let mut est_proc = hist();
    let mut plan_proc = hist();
    let mut to_est = hist();
    let mut est_to_plan = hist();
    let mut plan_to_sink = hist();
    let mut end_to_end = hist();
    let mut sent = 0u64;
    let run = Instant::now();
    let mut next = Instant::now();
    while run.elapsed() < Duration::from_secs(10) {
        src.tick();
        sent += 1;
        while let Some(r) = refs.receive() {
            let h = r.msg.header.trace.hops();
            let e = h.iter().position(|x| x.node_id == NodeId::Estimator as u64);
            let q = h.iter().position(|x| x.node_id == NodeId::Planner as u64);
            if let (Some(e), Some(q)) = (e, q) {
                let _ = to_est.record(h[e].recv_ns.saturating_sub(h[0].send_ns).max(1));
                let _ = est_proc.record(h[e].send_ns.saturating_sub(h[e].recv_ns).max(1));
                let _ = est_to_plan.record(h[q].recv_ns.saturating_sub(h[e].send_ns).max(1));
                let _ = plan_proc.record(h[q].send_ns.saturating_sub(h[q].recv_ns).max(1));
                let _ = plan_to_sink.record(r.recv_ns.saturating_sub(h[q].send_ns).max(1));
                let _ = end_to_end.record(
                    r.recv_ns
                        .saturating_sub(r.msg.header.trace.origin_ns)
                        .max(1),
                );
            }
        }
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    let wall = run.elapsed().as_secs_f64();
    let cpu1 = (cpu_seconds(est.id()), cpu_seconds(planner.id()));
    println!(
        "120 Hz mocap for {wall:.1} s: {sent} body samples, {} references",
        plan_proc.len()
    );
    println!(
        "{:<34} {:>9} {:>9} {:>9} {:>8}",
        "µs", "p50", "p99", "max", "n"
    );
    row("estimator processing", &est_proc);
    row("planner processing", &plan_proc);
    row("transport harness → estimator", &to_est);
    row("transport estimator → planner", &est_to_plan);
    row("transport planner → harness", &plan_to_sink);
    row("end to end (mocap → reference rx)", &end_to_end);
    for (name, a, b) in [("estimator", cpu0.0, cpu1.0), ("planner", cpu0.1, cpu1.1)] {
        if let (Some(a), Some(b)) = (a, b) {
            println!(
                "cpu {name:<10} {:.3} s over {wall:.1} s ({:.1} % of one core)",
                b - a,
                100.0 * (b - a) / wall
            );
        }
    }
}
