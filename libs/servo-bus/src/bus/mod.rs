//! The servo bus abstraction the arm driver uses, with joint mapping and
//! statistics shared by the Dynamixel and AK implementations.

pub mod ak;
pub mod dynamixel;
pub mod open;
pub mod timing;

pub use ak::{AkBus, AkBusConfig};
pub use dynamixel::{DynamixelBus, DynamixelBusConfig};
pub use open::{BusSpec, open_bus};
pub use timing::BusTiming;

use std::time::Duration;

use crate::error::{Error, Result};

/// How one joint maps onto its servo:
/// `servo_rad = offset_rad + direction · scale · joint_rad`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointMapping {
    /// Servo id on the bus (Dynamixel id, or AK CAN id).
    pub servo_id: u8,
    /// Servo angle at joint angle 0, rad.
    pub offset_rad: f64,
    /// +1 or −1.
    pub direction: f64,
    /// Servo radians per joint radian (gear ratio), positive.
    pub scale: f64,
}

impl JointMapping {
    /// Identity mapping for `servo_id`.
    pub fn new(servo_id: u8) -> Self {
        Self {
            servo_id,
            offset_rad: 0.0,
            direction: 1.0,
            scale: 1.0,
        }
    }

    /// Checks direction = ±1, a finite positive scale and a finite offset.
    pub fn validate(&self) -> Result<()> {
        if self.direction != 1.0 && self.direction != -1.0 {
            return Err(Error::Config(format!(
                "joint on servo {}: direction must be +1 or -1, got {}",
                self.servo_id, self.direction
            )));
        }
        if !(self.scale.is_finite() && self.scale > 0.0 && self.offset_rad.is_finite()) {
            return Err(Error::Config(format!(
                "joint on servo {}: scale must be finite and positive, offset finite",
                self.servo_id
            )));
        }
        Ok(())
    }

    /// Servo angle for a joint angle.
    pub fn joint_to_servo(&self, joint_rad: f64) -> f64 {
        self.offset_rad + self.direction * self.scale * joint_rad
    }

    /// Joint angle for a servo angle.
    pub fn servo_to_joint(&self, servo_rad: f64) -> f64 {
        (servo_rad - self.offset_rad) / (self.direction * self.scale)
    }

    /// Joint rate for a servo rate.
    pub fn servo_to_joint_rate(&self, servo_radps: f64) -> f64 {
        servo_radps / (self.direction * self.scale)
    }

    /// Servo rate for a joint rate.
    pub fn joint_to_servo_rate(&self, joint_radps: f64) -> f64 {
        self.direction * self.scale * joint_radps
    }
}

/// Default joint mappings: identity on servo ids 1..=n.
pub fn default_joints(n: u8) -> Vec<JointMapping> {
    (1..=n).map(JointMapping::new).collect()
}

/// Validates a joint list: each mapping valid, ids unique, at least one joint.
pub fn validate_joints(joints: &[JointMapping]) -> Result<()> {
    if joints.is_empty() {
        return Err(Error::Config("no joints configured".into()));
    }
    for (i, j) in joints.iter().enumerate() {
        j.validate()?;
        if joints[..i].iter().any(|k| k.servo_id == j.servo_id) {
            return Err(Error::Config(format!("servo id {} used twice", j.servo_id)));
        }
    }
    Ok(())
}

/// One joint's measurement from the last bus cycle, in joint coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointReading {
    /// Joint angle, rad (the last good value when `ok` is false; 0 before any).
    pub position_rad: f64,
    /// Joint rate, rad/s (as for `position_rad`).
    pub velocity_radps: f64,
    /// True when the servo answered in this cycle.
    pub ok: bool,
}

/// A gripper servo on the arm's bus: a Dynamixel X-series servo with
/// current sensing (XM430 class) in current-based position control
/// (Operating Mode 11 = 5), its current limited by Goal Current (102), so
/// that it closes on an object and holds it without stalling at full
/// current. Positions are servo-shaft angles, rad, in the bus's tick
/// convention (`zero_tick` is 0 rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperConfig {
    /// Servo id on the bus (not one of the joints').
    pub servo_id: u8,
    /// Goal angle of the open jaws, rad.
    pub open_rad: f64,
    /// Goal angle of the closed jaws (nothing between them), rad.
    pub closed_rad: f64,
    /// Current limit written to Goal Current (102), mA.
    pub current_limit_ma: f64,
    /// A hold: the jaws stopped at least this far short of `closed_rad`, rad ...
    pub hold_margin_rad: f64,
    /// ... with at least this share of the current limit, (0, 1].
    pub hold_current_fraction: f64,
    /// mA per unit of Goal Current (102) and Present Current (126):
    /// [`table::CURRENT_UNIT_MA_XM430`](crate::dynamixel::table::CURRENT_UNIT_MA_XM430) for an XM430.
    pub current_unit_ma: f64,
}

impl GripperConfig {
    /// Checks finite angles that differ, and a positive current limit that
    /// fits Goal Current's 16 bits.
    pub fn validate(&self) -> Result<()> {
        let ok = self.open_rad.is_finite()
            && self.closed_rad.is_finite()
            && self.open_rad != self.closed_rad
            && self.current_unit_ma.is_finite()
            && self.current_unit_ma > 0.0
            && self.current_limit_ma.is_finite()
            && self.current_limit_ma > 0.0
            && self.current_limit_ma / self.current_unit_ma <= f64::from(i16::MAX)
            && self.hold_margin_rad > 0.0
            && self.hold_margin_rad < (self.closed_rad - self.open_rad).abs()
            && self.hold_current_fraction > 0.0
            && self.hold_current_fraction <= 1.0;
        if ok {
            Ok(())
        } else {
            Err(Error::Config(format!(
                "gripper on servo {}: open and closed angles must be finite and differ, the current limit positive and within Goal Current's range, the hold margin inside the travel, the hold share in (0, 1]",
                self.servo_id
            )))
        }
    }

    /// True when a measurement shows the jaws holding something while
    /// commanded closed: stopped (at most [`HOLD_MAX_SPEED_RADPS`]) at least `hold_margin_rad` short of
    /// `closed_rad` (on the open side) with at least
    /// `hold_current_fraction` of the current limit.
    pub fn looks_held(&self, r: &GripperReading) -> bool {
        let towards = (self.closed_rad - self.open_rad).signum();
        let short = (self.closed_rad - r.position_rad) * towards;
        r.ok && short >= self.hold_margin_rad
            && r.velocity_radps.abs() <= HOLD_MAX_SPEED_RADPS
            && r.current_ma.abs() >= self.hold_current_fraction * self.current_limit_ma
    }

    /// The Goal Current (102) value of the limit (at least 1 unit).
    pub fn goal_current_raw(&self) -> i16 {
        (self.current_limit_ma / self.current_unit_ma)
            .round()
            .clamp(1.0, f64::from(i16::MAX)) as i16
    }
}

/// Largest gripper speed that counts as stopped for a hold, rad/s (4
/// units of the X series' 0.229 rpm).
pub const HOLD_MAX_SPEED_RADPS: f64 = 0.1;

/// The gripper servo's measurement of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GripperReading {
    /// Servo angle, rad (the last good value when `ok` is false).
    pub position_rad: f64,
    /// Servo rate, rad/s.
    pub velocity_radps: f64,
    /// Present Current (126), mA (signed: the sense of the torque).
    pub current_ma: f64,
    /// True when the servo answered in this cycle and is powered in mode 5.
    pub ok: bool,
}

/// Per-servo health.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ServoStats {
    /// Servo id.
    pub servo_id: u8,
    /// Flagged after `silent_after` consecutive cycles without an answer;
    /// cleared by the next answer. A silent servo is only probed every
    /// `probe_every` cycles so it does not slow the others down.
    pub silent: bool,
    /// Good answers received.
    pub replies: u64,
    /// Cycles in which the servo did not answer.
    pub misses: u64,
    /// Current run of cycles without an answer.
    pub consecutive_misses: u32,
    /// The servo reports a hardware alert (Dynamixel error bit 7).
    pub hardware_alert: bool,
    /// The last Hardware Error Status read (Dynamixel address 70; 0 when
    /// none, or not read yet).
    pub hardware_error: u8,
}

/// What a low-rate check of one servo found ([`ServoBus::check_servo`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ServoCheck {
    /// The servo answered the check.
    pub answered: bool,
    /// Its output is on (Dynamixel Torque Enable = 1; AK in MIT mode as far
    /// as the bus knows). False when it did not answer.
    pub powered: bool,
    /// Hardware Error Status (Dynamixel address 70); non-zero means the
    /// servo shut its output down and only a reboot clears it. 0 for AK.
    pub hardware_error: u8,
}

/// Bus-wide counters.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct BusStats {
    /// Read cycles run.
    pub cycles: u64,
    /// Status packets reporting an instruction error.
    pub status_errors: u64,
    /// Packets dropped for a bad CRC (Dynamixel).
    pub crc_errors: u64,
    /// Structurally bad packets, lines or replies.
    pub malformed: u64,
    /// Servo answers that did not arrive in time (per servo, per cycle).
    pub timeouts: u64,
    /// Requests sent again within a cycle.
    pub retries: u64,
    /// Bytes skipped while resynchronising (Dynamixel).
    pub garbage_bytes: u64,
    /// Commands the CAN adapter rejected (SLCAN BEL).
    pub adapter_errors: u64,
    /// Answers from unexpected ids or for no pending request.
    pub stray: u64,
    /// Per servo, in joint order.
    pub servos: Vec<ServoStats>,
}

impl BusStats {
    fn for_joints(joints: &[JointMapping]) -> Self {
        Self {
            servos: joints
                .iter()
                .map(|j| ServoStats {
                    servo_id: j.servo_id,
                    ..ServoStats::default()
                })
                .collect(),
            ..Self::default()
        }
    }

    /// True when any servo is flagged silent.
    pub fn any_silent(&self) -> bool {
        self.servos.iter().any(|s| s.silent)
    }
}

/// Retry and silence policy of a bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetryPolicy {
    /// How long to wait for all answers to one request (the whole Sync Read:
    /// with X-series servos at their default Return Delay Time of 500 µs,
    /// four answers take about 2.8 ms at 1 Mbaud; set Return Delay Time to 0
    /// or raise this).
    pub reply_timeout: Duration,
    /// How many times a request is repeated within a cycle for the servos
    /// that did not answer correctly.
    pub retries: u32,
    /// Consecutive missed cycles before a servo is flagged silent.
    pub silent_after: u32,
    /// A silent servo is asked once every this many cycles.
    pub probe_every: u32,
}

impl Default for RetryPolicy {
    fn default() -> Self {
        Self {
            reply_timeout: Duration::from_millis(3),
            retries: 1,
            silent_after: 3,
            probe_every: 10,
        }
    }
}

impl RetryPolicy {
    fn validate(&self) -> Result<()> {
        if self.reply_timeout.is_zero() || self.silent_after == 0 || self.probe_every == 0 {
            return Err(Error::Config(
                "reply_timeout, silent_after and probe_every must be positive".into(),
            ));
        }
        Ok(())
    }
}

/// A servo bus as the arm driver sees it: goals out, measurements in, all
/// in joint coordinates (the bus applies each joint's [`JointMapping`]).
pub trait ServoBus: Send {
    /// Number of joints on this bus.
    fn joint_count(&self) -> usize;
    /// Brings the servos up (Dynamixel: ping and torque enable; AK: enter
    /// MIT mode). Servos that do not answer are flagged silent; it fails
    /// only when none answers.
    fn start(&mut self) -> Result<()>;
    /// Sends goal positions (joint rad, one per joint). Non-finite values
    /// or a wrong count are rejected before anything is sent.
    fn write_goals(&mut self, goals_rad: &[f64]) -> Result<()>;
    /// Measures every joint. Servos that do not answer come back with
    /// `ok = false` and their last good values; the others are unaffected.
    /// The slice is the bus's own buffer, valid until the next call.
    fn read_states(&mut self) -> Result<&[JointReading]>;
    /// Releases the servos (torque off / exit MIT mode).
    fn stop(&mut self) -> Result<()>;
    /// Reads back one joint's servo state (Dynamixel: Torque Enable and
    /// Hardware Error Status). Meant for a low rate, one joint at a time.
    fn check_servo(&mut self, joint: usize) -> Result<ServoCheck>;
    /// Brings one joint's servo (back) up without moving it: its goal is
    /// set to its present position, then its output is switched on.
    /// Returns that position (joint rad), or `None` when it did not answer.
    fn power_up(&mut self, joint: usize) -> Result<Option<f64>>;
    /// Counters and per-servo health.
    fn stats(&self) -> BusStats;
    /// Step of the goal positions this bus can send for `joint`, in joint
    /// radians (a goal is rounded to the nearest step on the wire). The
    /// driver keeps its goals half a step inside the joint limits, so that
    /// rounding never puts a goal beyond a limit. 0 for an exact bus.
    fn goal_resolution_rad(&self, joint: usize) -> f64 {
        let _ = joint;
        0.0
    }
    /// The gripper servo on this bus, if one is configured (AK buses have
    /// none).
    fn gripper(&self) -> Option<GripperConfig> {
        None
    }
    /// Sets the gripper's goal angle (servo rad), sent with every following
    /// [`write_goals`](Self::write_goals) while the gripper is up. Until it
    /// is called the gripper keeps the goal it got when it was brought up
    /// (its present position). Non-finite values are rejected; without a
    /// gripper this does nothing.
    fn set_gripper_goal(&mut self, goal_rad: f64) -> Result<()> {
        let _ = goal_rad;
        Ok(())
    }
    /// Measures the gripper (one request per call); brings it (back) up
    /// when it was not. `ok = false` without a gripper.
    fn read_gripper(&mut self) -> Result<GripperReading> {
        Ok(GripperReading::default())
    }
}

/// Checks a goal vector: right length, every value finite.
pub(crate) fn check_goals(goals: &[f64], n: usize) -> Result<()> {
    if goals.len() != n {
        return Err(Error::Count {
            expected: n,
            got: goals.len(),
        });
    }
    if goals.iter().any(|g| !g.is_finite()) {
        return Err(Error::NonFinite("goal positions"));
    }
    Ok(())
}

/// Updates per-servo health after a cycle. `answered[i]` says whether joint
/// `i` answered; `asked[i]` whether it was asked at all.
pub(crate) fn account_cycle(
    stats: &mut BusStats,
    policy: &RetryPolicy,
    asked: &[bool],
    answered: &[bool],
) {
    for ((s, &a), &ok) in stats.servos.iter_mut().zip(asked).zip(answered) {
        if !a {
            continue;
        }
        if ok {
            s.replies += 1;
            s.consecutive_misses = 0;
            s.silent = false;
        } else {
            s.misses += 1;
            s.consecutive_misses = s.consecutive_misses.saturating_add(1);
            stats.timeouts += 1;
            if s.consecutive_misses >= policy.silent_after {
                s.silent = true;
            }
        }
    }
}

/// Which joints to ask this cycle: all that are not silent, plus the silent
/// ones whose probe is due.
pub(crate) fn due_joints(stats: &BusStats, policy: &RetryPolicy, cycle: u64) -> Vec<bool> {
    let mut out = Vec::with_capacity(stats.servos.len());
    due_joints_into(stats, policy, cycle, &mut out);
    out
}

/// [`due_joints`] into `out` (cleared first).
pub(crate) fn due_joints_into(
    stats: &BusStats,
    policy: &RetryPolicy,
    cycle: u64,
    out: &mut Vec<bool>,
) {
    let probe = cycle.is_multiple_of(u64::from(policy.probe_every));
    out.clear();
    out.extend(stats.servos.iter().map(|s| !s.silent || probe));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mapping_roundtrip_and_validation() {
        let m = JointMapping {
            servo_id: 2,
            offset_rad: 0.3,
            direction: -1.0,
            scale: 2.0,
        };
        assert!(m.validate().is_ok());
        assert!((m.joint_to_servo(0.5) - (0.3 - 1.0)).abs() < 1e-12);
        assert!((m.servo_to_joint(m.joint_to_servo(0.77)) - 0.77).abs() < 1e-12);
        assert!((m.servo_to_joint_rate(m.joint_to_servo_rate(-1.5)) + 1.5).abs() < 1e-12);
        let bad = JointMapping {
            direction: 0.5,
            ..m
        };
        assert!(bad.validate().is_err());
        let bad = JointMapping { scale: 0.0, ..m };
        assert!(bad.validate().is_err());
        assert!(validate_joints(&[m, m]).is_err());
        assert!(validate_joints(&[]).is_err());
        assert!(validate_joints(&default_joints(4)).is_ok());
    }

    #[test]
    fn silence_is_flagged_and_cleared() {
        let mut stats = BusStats::for_joints(&default_joints(2));
        let p = RetryPolicy {
            silent_after: 2,
            ..RetryPolicy::default()
        };
        account_cycle(&mut stats, &p, &[true, true], &[true, false]);
        assert!(!stats.servos[1].silent);
        account_cycle(&mut stats, &p, &[true, true], &[true, false]);
        assert!(stats.servos[1].silent && !stats.servos[0].silent);
        assert_eq!(stats.timeouts, 2);
        assert_eq!(due_joints(&stats, &p, 3), vec![true, false]);
        assert_eq!(due_joints(&stats, &p, 10), vec![true, true]);
        account_cycle(&mut stats, &p, &[true, true], &[true, true]);
        assert!(!stats.servos[1].silent);
        assert_eq!(stats.servos[0].replies, 3);
    }

    #[test]
    fn goals_checked() {
        assert!(check_goals(&[0.0, 1.0], 2).is_ok());
        assert!(matches!(check_goals(&[0.0], 2), Err(Error::Count { .. })));
        assert!(matches!(
            check_goals(&[0.0, f64::INFINITY], 2),
            Err(Error::NonFinite(_))
        ));
    }
}
