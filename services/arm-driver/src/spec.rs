//! The airframe's bus and limit settings as the driver's types.

use std::time::Duration;

use uam_config::bus::{gripper_config, joint_mappings, mit_ranges, tick_scale};
use uam_config::{Airframe, BusKind};
use uam_servo_bus::slcan::Bitrate;
use uam_servo_bus::transport::SerialConfig;
use uam_servo_bus::{AkBusConfig, BusSpec, BusTiming, DynamixelBusConfig, RetryPolicy};

use crate::{CoreConfig, CoreError};

/// The bus to open, from `arm.bus` and the joints' servo mappings.
///
/// Serial ports are opened exclusively (TIOCEXCL and an exclusive flock),
/// so that a second driver on the same port fails to start; the reply
/// timeout and the retries come from `timeout_ms` and `retries`; SLCAN
/// needs one of the standard CAN bitrates.
pub fn bus_spec(a: &Airframe) -> Result<BusSpec, CoreError> {
    let bus = &a.arm.bus;
    if bus.device.trim().is_empty() {
        return Err(CoreError::Config("arm.bus.device is empty".into()));
    }
    if !(bus.timeout_ms.is_finite() && bus.timeout_ms > 0.0 && bus.timeout_ms <= 1000.0) {
        return Err(CoreError::Config(format!(
            "arm.bus.timeout_ms must be in (0, 1000], got {}",
            bus.timeout_ms
        )));
    }
    let joints = joint_mappings(a);
    if joints.iter().any(|j| j.servo_id == 0) {
        return Err(CoreError::Config("a joint has servo id 0".into()));
    }
    let policy = RetryPolicy {
        reply_timeout: Duration::from_secs_f64(bus.timeout_ms / 1000.0),
        retries: bus.retries,
        ..RetryPolicy::default()
    };
    let serial = SerialConfig {
        baud: bus.baud,
        exclusive: true,
        ..SerialConfig::new(bus.device.clone())
    };
    let ak = AkBusConfig {
        joints: joints.clone(),
        ranges: mit_ranges(&bus.ak),
        kp: bus.ak.kp,
        kd: bus.ak.kd,
        master_id: bus.ak.master_id,
        policy,
    };
    Ok(match bus.kind {
        BusKind::Dynamixel => BusSpec::Dynamixel {
            serial,
            config: DynamixelBusConfig {
                joints,
                ticks: tick_scale(bus),
                policy,
                gripper: gripper_config(a),
            },
        },
        BusKind::AkSlcan => BusSpec::AkSlcan {
            serial,
            bitrate: Bitrate::from_bps(bus.can_bitrate).ok_or_else(|| {
                CoreError::Config(format!(
                    "arm.bus.can_bitrate {} is not an SLCAN bitrate",
                    bus.can_bitrate
                ))
            })?,
            config: ak,
        },
        BusKind::AkSocketcan => BusSpec::AkSocketCan {
            iface: bus.device.clone(),
            config: ak,
        },
    })
}

/// The bus's wire time per goal write and per state read
/// ([`BusTiming`], from `arm.bus.kind`, `baud`, `can_bitrate` and the
/// joint count), and the shortest spacing of goal writes it allows with
/// the states read at `arm.bus.rate_hz`. An error names the keys when the
/// reads alone would take more than
/// [`BUS_SHARE`](uam_servo_bus::bus::timing::BUS_SHARE) of the bus.
pub fn bus_timing(a: &Airframe) -> Result<(BusTiming, Duration), CoreError> {
    let bus = &a.arm.bus;
    let n = a.arm.joints.len();
    let t = match bus.kind {
        BusKind::Dynamixel if gripper_config(a).is_some() => {
            BusTiming::dynamixel(n, bus.baud).with_gripper(bus.baud)
        }
        BusKind::Dynamixel => BusTiming::dynamixel(n, bus.baud),
        BusKind::AkSlcan => BusTiming::ak_slcan(n, bus.baud, bus.can_bitrate),
        BusKind::AkSocketcan => BusTiming::ak_can(n, bus.can_bitrate),
    };
    let spacing = t.min_write_spacing(bus.rate_hz).ok_or_else(|| {
        CoreError::Config(format!(
            "arm.bus.rate_hz {} is too fast for the bus: a state read takes {:.0} µs on the wire at arm.bus.baud {} / arm.bus.can_bitrate {}, {:.0} % of the bus at that rate",
            bus.rate_hz,
            t.read.as_secs_f64() * 1e6,
            bus.baud,
            bus.can_bitrate,
            100.0 * t.load(0.0, bus.rate_hz)
        ))
    })?;
    Ok((t, spacing))
}

/// The core's limits from the joints, staleness from `timeouts.reference_ms`,
/// narrowed to the fixed envelope ([`crate::envelope::within_envelope`]).
pub fn core_config(a: &Airframe) -> Result<CoreConfig, CoreError> {
    let j = &a.arm.joints;
    let mut c = CoreConfig::new(
        j.iter().map(|j| j.limit_rad[0]).collect(),
        j.iter().map(|j| j.limit_rad[1]).collect(),
        j.iter().map(|j| j.velocity_radps[0]).collect(),
        j.iter().map(|j| j.velocity_radps[1]).collect(),
    );
    let ms = a.timeouts.reference_ms;
    if !(ms.is_finite() && ms > 0.0) {
        return Err(CoreError::Config(format!(
            "timeouts.reference_ms must be positive, got {ms}"
        )));
    }
    c.stale_timeout_ns = (ms * 1e6) as u64;
    c.validate()?;
    Ok(crate::envelope::within_envelope(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(sets: &[&str]) -> Airframe {
        let s: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Airframe::paper_with(&s).unwrap()
    }

    #[test]
    fn bus_timing_follows_the_baud_rate_and_refuses_a_bus_too_slow_for_its_reads() {
        let (t, spacing) = bus_timing(&Airframe::paper()).unwrap();
        // Four Dynamixels and the gripper at 1 Mbaud. The gripper adds 5
        // bytes to the write (340 µs → 390 µs) and one Read of 14 + 21
        // bytes to each cycle's read (940 µs → 1290 µs): at 100 Hz reads
        // take 12.9 % of the bus instead of 9.4 %, and writes may go out
        // every 0.39 / (0.5 − 0.129) = 1.05 ms instead of at the 1 kHz cap.
        assert_eq!(t.write, Duration::from_micros(390));
        assert_eq!(t.read, Duration::from_micros(1290));
        assert!(
            (spacing.as_secs_f64() - 0.390e-3 / 0.371).abs() < 1e-6,
            "{spacing:?}"
        );
        let no_gripper = BusTiming::dynamixel(4, 1_000_000);
        assert_eq!(no_gripper.write, Duration::from_micros(340));
        assert_eq!(no_gripper.read, Duration::from_micros(940));
        assert_eq!(
            no_gripper.min_write_spacing(100.0),
            Some(Duration::from_millis(1))
        );
        // 115200 baud: a read takes 11.2 ms, too much at 100 Hz, room at 40 Hz.
        assert!(bus_timing(&with(&["arm.bus.baud=115200"])).is_err());
        let (slow, s2) = bus_timing(&with(&["arm.bus.baud=115200", "arm.bus.rate_hz=40"])).unwrap();
        assert!(slow.write > t.write * 8);
        assert!(s2 > Duration::from_millis(16), "{s2:?}");
        let e = bus_timing(&with(&["arm.bus.baud=9600"])).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("arm.bus.rate_hz") && msg.contains("arm.bus.baud"),
            "{msg}"
        );
        let (ak, _) =
            bus_timing(&with(&["arm.bus.kind=ak-socketcan", "arm.bus.device=can0"])).unwrap();
        assert_eq!(ak.write, ak.read);
    }

    #[test]
    fn paper_airframe_is_a_dynamixel_bus_with_x_series_defaults() {
        let BusSpec::Dynamixel { serial, config } = bus_spec(&Airframe::paper()).unwrap() else {
            panic!("not dynamixel");
        };
        assert_eq!(serial.path, "/dev/ttyUSB0");
        assert_eq!(serial.baud, 1_000_000);
        assert!(serial.exclusive);
        let ids: Vec<u8> = config.joints.iter().map(|j| j.servo_id).collect();
        assert_eq!(ids, [1, 2, 3, 4]);
        assert_eq!(config.ticks.ticks_per_rev, 4096);
        assert_eq!(config.ticks.zero_tick, 2048);
        assert_eq!(config.policy.reply_timeout, Duration::from_millis(3));
        assert_eq!(config.policy.retries, 1);
    }

    #[test]
    fn ak_kinds_carry_device_bitrate_and_gains() {
        let a = with(&[
            "arm.bus.kind=ak-slcan",
            "arm.bus.device=/dev/pts/9",
            "arm.bus.can_bitrate=500000",
            "arm.bus.ak.kp=35.0",
            "arm.bus.timeout_ms=5.0",
            "arm.bus.retries=2",
        ]);
        let BusSpec::AkSlcan {
            serial,
            bitrate,
            config,
        } = bus_spec(&a).unwrap()
        else {
            panic!("not slcan");
        };
        assert_eq!(serial.path, "/dev/pts/9");
        assert_eq!(bitrate, Bitrate::K500);
        assert_eq!(config.kp, 35.0);
        assert_eq!(config.policy.reply_timeout, Duration::from_millis(5));
        assert_eq!(config.policy.retries, 2);
        let a = with(&["arm.bus.kind=ak-socketcan", "arm.bus.device=vcan0"]);
        let BusSpec::AkSocketCan { iface, config } = bus_spec(&a).unwrap() else {
            panic!("not socketcan");
        };
        assert_eq!(iface, "vcan0");
        assert_eq!(config.joints.len(), 4);
    }

    #[test]
    fn bad_bus_settings_are_refused() {
        let a = with(&["arm.bus.kind=ak-slcan", "arm.bus.can_bitrate=300000"]);
        assert!(matches!(bus_spec(&a), Err(CoreError::Config(m)) if m.contains("300000")));
        let mut a = Airframe::paper();
        a.arm.bus.device = " ".into();
        assert!(bus_spec(&a).is_err());
        let mut a = Airframe::paper();
        a.arm.bus.timeout_ms = f64::NAN;
        assert!(bus_spec(&a).is_err());
    }

    #[test]
    fn core_limits_follow_the_joints_and_the_reference_timeout() {
        let a = with(&["timeouts.reference_ms=250.0"]);
        let c = core_config(&a).unwrap();
        assert_eq!(c.q_min_rad, [0.0, -1.25, -1.0, -0.5]);
        assert_eq!(c.qdot_max_radps, [0.0, 0.45, 0.3, 0.15]);
        assert_eq!(c.stale_timeout_ns, 250_000_000);
    }
}
