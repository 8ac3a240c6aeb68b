//! Bus cycle time and write latency of the driver at 100 Hz over a
//! pseudo-terminal, for the Dynamixel and the AK-over-SLCAN bus.
//!
//! Two measurements per bus:
//! - the real `uam-arm-driver` binary against emulated servos in this
//!   process, references published at 100 Hz: from the `trace/hops`
//!   messages, reference publish → bytes written (`wire_ns − origin`,
//!   which includes the wait for the next cycle), reference receive →
//!   written (the driver's own part), and from the joint states caused by
//!   the same references, written → joint state published (the read);
//! - the driver's cycle (`ArmDriver::cycle`: integrate, write, read) timed
//!   in this process against the same emulators.
//!
//! References and cycles both run at 100 Hz, so "ref publish → written"
//! is mostly the wait for the next cycle and depends on the phase between
//! the two clocks (0–10 ms); "ref receive → written" likewise. On the AK
//! bus `write_goals` is the whole exchange (a motor's reply to its command
//! is its measurement), so "written" comes after the replies there.
//!
//! `cargo bench -p uam-arm-driver --bench bus_cycle [-- SECONDS]`
//! (`--profile dev` reuses the test build's dependencies).

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use common::{DriverProcess, Emu, Stack, sets};
use uam_arm_driver::{ArmDriver, bus_spec, core_config};
use uam_config::Airframe;
use uam_msgs::NodeId;
use uam_runtime::mono_ns;
use uam_servo_emu::{AkEmuConfig, DynamixelEmuConfig, EmulatedAkMotors, EmulatedDynamixelBus};
use uam_stats::quantile;
use uam_test_support::unique_prefix;

fn stats(mut v: Vec<f64>) -> String {
    if v.is_empty() {
        return format!("{:>8} {:>8} {:>8} {:>8}", "-", "-", "-", "-");
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| quantile(&v, p);
    format!(
        "{:>8.3} {:>8.3} {:>8.3} {:>8.3}",
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0)
    )
}

fn row(bus: &str, what: &str, v: Vec<f64>) {
    println!("{bus:<10} {what:<34} {:>6} {}", v.len(), stats(v));
}

fn binary(bus: &str, kind: &str, emu: &dyn Emu, secs: f64) {
    let p = unique_prefix(&format!("bench-{kind}"));
    let mut stack = Stack::new(&p);
    let _driver = DriverProcess::spawn(&p, &sets(kind, &emu.device()));
    stack.wait_first_state(Duration::from_secs(60));
    stack.idle(0.3);
    let n0 = stack.states.len();
    stack.stream([0.0, 0.05, -0.05, 0.02], 100.0, secs);
    stack.idle(0.2);
    let ms = |ns: u64| ns as f64 * 1e-6;
    let mut e2e = Vec::new();
    let mut drv = Vec::new();
    let mut read = Vec::new();
    for h in &stack.traces {
        let t = &h.header.trace;
        let Some(last) = t.last() else { continue };
        e2e.push(ms(h.wire_ns.saturating_sub(t.origin_ns)));
        drv.push(ms(h.wire_ns.saturating_sub(last.recv_ns)));
        let state = stack.states.iter().find(|s| {
            s.header.trace.trace_id == t.trace_id
                && s.header.trace.hops().len() == 2
                && s.header.trace.hops()[0].node_id == NodeId::Planner as u64
        });
        if let Some(s) = state.and_then(|s| s.header.trace.last()) {
            read.push(ms(s.send_ns.saturating_sub(h.wire_ns)));
        }
    }
    let states = &stack.states[n0..];
    let period: Vec<f64> = states
        .windows(2)
        .map(|w| ms(w[1].header.stamp_ns.saturating_sub(w[0].header.stamp_ns)))
        .collect();
    row(bus, "binary: ref publish -> written", e2e);
    row(bus, "binary: ref receive -> written", drv);
    row(bus, "binary: written -> joint state out", read);
    row(bus, "binary: joint state period", period);
    let h = uam_msgs::counters::ArmDriver::from_slots(stack.last_health().counters);
    println!(
        "{bus:<10} binary: {} refs, {} hop traces, crc {} timeouts {} retries {}",
        stack.sent.len(),
        stack.traces.len(),
        h.crc_errors,
        h.timeouts,
        h.retries
    );
}

fn in_process(bus: &str, kind: &str, emu: &dyn Emu, secs: f64) {
    let sets: Vec<String> = sets(kind, &emu.device());
    let a = Airframe::paper_with(&sets).unwrap();
    let spec = bus_spec(&a).unwrap();
    let bus_dev = uam_servo_bus::open_bus(&spec).unwrap();
    let mut d = ArmDriver::start(bus_dev, core_config(&a).unwrap(), 100.0).unwrap();
    let mut r = uam_msgs::JointVelocityRef {
        count: 4,
        ..Default::default()
    };
    r.qdot_radps[1] = 0.05;
    let period = Duration::from_millis(10);
    let start = Instant::now();
    let mut next = start;
    let mut cycle = Vec::new();
    while start.elapsed().as_secs_f64() < secs {
        let now = mono_ns();
        r.header.stamp_ns = now;
        let _ = d.on_reference(&r, now);
        let t0 = Instant::now();
        let out = d.cycle(now);
        cycle.push(t0.elapsed().as_secs_f64() * 1e3);
        assert_eq!(out.state.servo_ok_mask, 0b1111);
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    let _ = d.release();
    row(bus, "in-process: cycle (write + read)", cycle);
}

fn main() {
    let secs: f64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(5.0);
    println!("100 Hz bus cycle over a pty, {secs} s per run; times in ms");
    println!(
        "{:<10} {:<34} {:>6} {:>8} {:>8} {:>8} {:>8}",
        "bus", "measure", "n", "p50", "p90", "p99", "max"
    );
    let dxl = EmulatedDynamixelBus::spawn(DynamixelEmuConfig::default()).unwrap();
    binary("dynamixel", "dynamixel", &dxl, secs);
    in_process("dynamixel", "dynamixel", &dxl, secs);
    drop(dxl);
    let ak = EmulatedAkMotors::spawn(AkEmuConfig::default()).unwrap();
    binary("ak-slcan", "ak-slcan", &ak, secs);
    in_process("ak-slcan", "ak-slcan", &ak, secs);
}
