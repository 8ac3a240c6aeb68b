//! Bus cycle benchmark over pseudo-terminals: the Dynamixel bus against the
//! emulated X-series bus, and the AK bus over SLCAN against the emulated
//! motors, each cycling write+read at 100 Hz with the default retry policy.
//! Prints p50/p99/max of the goal write and of the whole cycle; with the
//! gripper servo (an XM430 on id 5, as in the paper airframe) also of its
//! read (one Read of 126..136 per cycle; its goal rides in the Sync Write).
//!
//! `cargo bench -p uam-servo-bus --bench bus_cycle`; `BUS_BENCH_CYCLES`
//! sets the number of cycles per bus (default 1000).

use std::time::{Duration, Instant};

use uam_servo_bus::bus::{
    AkBus, AkBusConfig, DynamixelBus, DynamixelBusConfig, GripperConfig, ServoBus,
};
use uam_servo_bus::dynamixel::table;
use uam_servo_bus::slcan::Bitrate;
use uam_servo_bus::transport::{SerialConfig, SlcanTransport};
use uam_servo_emu::{AkEmuConfig, DynamixelEmuConfig, EmulatedAkMotors, EmulatedDynamixelBus};
use uam_stats::Summary;

struct Samples {
    write_us: Vec<f64>,
    cycle_us: Vec<f64>,
    gripper_us: Vec<f64>,
    not_ok: usize,
}

fn measure(bus: &mut dyn ServoBus, cycles: usize) -> Samples {
    let n = bus.joint_count();
    let mut s = Samples {
        write_us: Vec::with_capacity(cycles),
        cycle_us: Vec::with_capacity(cycles),
        gripper_us: Vec::with_capacity(cycles),
        not_ok: 0,
    };
    let period = Duration::from_millis(10);
    let mut next = Instant::now();
    for k in 0..cycles {
        let phase = k as f64 * 0.01;
        let goals: Vec<f64> = (0..n).map(|j| 0.5 * (phase + j as f64).sin()).collect();
        let t0 = Instant::now();
        if bus.write_goals(&goals).is_err() {
            s.not_ok += n;
        }
        let t1 = Instant::now();
        match bus.read_states() {
            Ok(r) => s.not_ok += r.iter().filter(|x| !x.ok).count(),
            Err(_) => s.not_ok += n,
        }
        let mut t2 = Instant::now();
        if bus.gripper().is_some() {
            if !bus.read_gripper().is_ok_and(|g| g.ok) {
                s.not_ok += 1;
            }
            let t3 = Instant::now();
            s.gripper_us.push((t3 - t2).as_secs_f64() * 1e6);
            t2 = t3;
        }
        s.write_us.push((t1 - t0).as_secs_f64() * 1e6);
        s.cycle_us.push((t2 - t0).as_secs_f64() * 1e6);
        next += period;
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    s
}

fn row(name: &str, what: &str, v: &mut [f64]) {
    let s = Summary::of(v);
    println!(
        "{name:<22} {what:<7} {:>9.0} {:>9.0} {:>9.0}",
        s.p50, s.p99, s.max
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cycles: usize = std::env::var("BUS_BENCH_CYCLES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);

    println!("bus cycle over a pty at 100 Hz, 4 joints, {cycles} cycles per row (µs)");
    println!(
        "{:<22} {:<7} {:>9} {:>9} {:>9}",
        "bus", "what", "p50", "p99", "max"
    );
    let mut notes = Vec::new();
    for wire in [false, true] {
        let dxl_emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig {
            wire_baud: wire.then_some(1_000_000),
            ..DynamixelEmuConfig::default()
        })?;
        let mut dxl = DynamixelBus::open(
            &SerialConfig::new(dxl_emu.device_path()),
            DynamixelBusConfig::default(),
        )?;
        dxl.start()?;
        let mut d = measure(&mut dxl, cycles);
        let name = if wire {
            "dynamixel 1 Mbaud wire"
        } else {
            "dynamixel pty"
        };
        row(name, "write", &mut d.write_us);
        row(name, "cycle", &mut d.cycle_us);
        let s = dxl.stats();
        notes.push(format!(
            "{name}: {} readings missing, timeouts {}, retries {}, crc {}",
            d.not_ok, s.timeouts, s.retries, s.crc_errors
        ));

        let grip_emu = EmulatedDynamixelBus::spawn(DynamixelEmuConfig {
            ids: vec![1, 2, 3, 4, 5],
            wire_baud: wire.then_some(1_000_000),
            ..DynamixelEmuConfig::default()
        })?;
        let mut grip = DynamixelBus::open(
            &SerialConfig::new(grip_emu.device_path()),
            DynamixelBusConfig {
                gripper: Some(GripperConfig {
                    servo_id: 5,
                    open_rad: 0.0,
                    closed_rad: 1.2,
                    current_limit_ma: 300.0,
                    hold_margin_rad: 0.05,
                    hold_current_fraction: 0.8,
                    current_unit_ma: table::CURRENT_UNIT_MA_XM430,
                }),
                ..DynamixelBusConfig::default()
            },
        )?;
        grip.start()?;
        grip.set_gripper_goal(1.2)?;
        let mut g = measure(&mut grip, cycles);
        let name = if wire {
            "dxl+gripper 1 Mbaud"
        } else {
            "dxl+gripper pty"
        };
        row(name, "write", &mut g.write_us);
        row(name, "gripper", &mut g.gripper_us);
        row(name, "cycle", &mut g.cycle_us);
        notes.push(format!("{name}: {} readings missing", g.not_ok));

        let ak_emu = EmulatedAkMotors::spawn(AkEmuConfig {
            can_bitrate: wire.then_some(1_000_000),
            ..AkEmuConfig::default()
        })?;
        let t = SlcanTransport::open(&SerialConfig::new(ak_emu.device_path()), Bitrate::M1)?;
        let mut ak = AkBus::new(t, AkBusConfig::default())?;
        ak.start()?;
        let mut a = measure(&mut ak, cycles);
        let name = if wire {
            "ak slcan, 1 Mbit CAN"
        } else {
            "ak slcan pty"
        };
        row(name, "write", &mut a.write_us);
        row(name, "cycle", &mut a.cycle_us);
        let s = ak.stats();
        notes.push(format!(
            "{name}: {} readings missing, timeouts {}, retries {}, malformed {}",
            a.not_ok, s.timeouts, s.retries, s.malformed
        ));
    }
    for n in notes {
        println!("{n}");
    }
    println!("(wire rows delay each answer by the bytes'/frames' time on the wire;");
    println!(" ak: the write is the whole exchange, the read returns its replies)");
    Ok(())
}
