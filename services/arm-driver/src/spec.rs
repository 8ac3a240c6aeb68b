//! The airframe's bus and limit settings as the driver's types.

use std::time::Duration;

use uam_config::bus::{joint_mappings, mit_ranges, tick_scale};
use uam_config::{Airframe, BusKind};
use uam_servo_bus::slcan::Bitrate;
use uam_servo_bus::transport::SerialConfig;
use uam_servo_bus::{AkBusConfig, BusSpec, DynamixelBusConfig, RetryPolicy};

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

/// The core's limits from the joints, staleness from `timeouts.reference_ms`.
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
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(sets: &[&str]) -> Airframe {
        let s: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Airframe::paper_with(&s).unwrap()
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
