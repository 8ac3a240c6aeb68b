//! X-series control table addresses and unit conversions.

/// Model number (2 bytes, EEPROM).
pub const MODEL_NUMBER: u16 = 0;
/// Firmware version (1 byte).
pub const FIRMWARE_VERSION: u16 = 6;
/// Servo id (1 byte, EEPROM).
pub const ID: u16 = 7;
/// Operating mode (1 byte, EEPROM); 3 = position control. EEPROM: it can
/// be written only while Torque Enable (64) is 0 (otherwise the servo
/// answers with an access error).
pub const OPERATING_MODE: u16 = 11;
/// Operating mode 3: position control (one turn).
pub const MODE_POSITION: u8 = 3;
/// Operating mode 5: current-based position control: the servo goes to its
/// Goal Position (116) with its current limited by Goal Current (102), so
/// that it holds an object it meets without stalling at full current.
pub const MODE_CURRENT_BASED_POSITION: u8 = 5;
/// Current limit (2 bytes, EEPROM), units of the model's current unit.
pub const CURRENT_LIMIT: u16 = 38;
/// Torque enable (1 byte): 1 on, 0 off.
pub const TORQUE_ENABLE: u16 = 64;
/// LED (1 byte).
pub const LED: u16 = 65;
/// Hardware error status (1 byte).
pub const HARDWARE_ERROR_STATUS: u16 = 70;
/// Goal current (2 bytes, signed, units of the model's current unit; at
/// most Current Limit (38)): the current limit of mode 5.
pub const GOAL_CURRENT: u16 = 102;
/// Goal position (4 bytes, signed ticks).
pub const GOAL_POSITION: u16 = 116;
/// Present current (2 bytes, signed, units of the model's current unit).
pub const PRESENT_CURRENT: u16 = 126;
/// Start of the combined current + velocity + position read of a gripper.
pub const GRIPPER_STATE_ADDRESS: u16 = PRESENT_CURRENT;
/// Length of that read (126..136).
pub const GRIPPER_STATE_LENGTH: u16 = 10;
/// Current unit of the XM430 (W210, W350), mA per unit of Goal Current
/// (102) and Present Current (126).
pub const CURRENT_UNIT_MA_XM430: f64 = 2.69;
/// Model number of the XM430-W350.
pub const MODEL_XM430_W350: u16 = 1020;
/// Present velocity (4 bytes, signed, units of [`VELOCITY_UNIT_RPM`]).
pub const PRESENT_VELOCITY: u16 = 128;
/// Present position (4 bytes, signed ticks).
pub const PRESENT_POSITION: u16 = 132;
/// Start of the combined velocity + position read.
pub const STATE_ADDRESS: u16 = PRESENT_VELOCITY;
/// Length of the combined velocity + position read (128..136).
pub const STATE_LENGTH: u16 = 8;

/// Present-velocity unit of the X series, in revolutions per minute.
pub const VELOCITY_UNIT_RPM: f64 = 0.229;
/// Model number the emulator reports (XL430-W250).
pub const MODEL_XL430_W250: u16 = 1060;

/// Splits an 8-byte state read (address 128) into (velocity, position) raw values.
pub fn split_state(data: &[u8]) -> Option<(i32, i32)> {
    if data.len() < usize::from(STATE_LENGTH) {
        return None;
    }
    let vel = i32::from_le_bytes([data[0], data[1], data[2], data[3]]);
    let pos = i32::from_le_bytes([data[4], data[5], data[6], data[7]]);
    Some((vel, pos))
}

/// Splits a 10-byte gripper read (address 126) into (current, velocity,
/// position) raw values.
pub fn split_gripper_state(data: &[u8]) -> Option<(i16, i32, i32)> {
    if data.len() < usize::from(GRIPPER_STATE_LENGTH) {
        return None;
    }
    let cur = i16::from_le_bytes([data[0], data[1]]);
    let (vel, pos) = split_state(&data[2..])?;
    Some((cur, vel, pos))
}

/// Conversion between servo ticks and servo-shaft radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickScale {
    /// Ticks per revolution (4096 for the X series).
    pub ticks_per_rev: u32,
    /// Tick that means 0 rad (2048).
    pub zero_tick: i32,
    /// Velocity unit in rpm (0.229).
    pub velocity_unit_rpm: f64,
    /// Lowest goal tick sent (0 in position mode).
    pub min_tick: i32,
    /// Highest goal tick sent (4095 in position mode).
    pub max_tick: i32,
}

impl Default for TickScale {
    fn default() -> Self {
        Self {
            ticks_per_rev: 4096,
            zero_tick: 2048,
            velocity_unit_rpm: VELOCITY_UNIT_RPM,
            min_tick: 0,
            max_tick: 4095,
        }
    }
}

impl TickScale {
    /// Radians per tick.
    pub fn rad_per_tick(&self) -> f64 {
        std::f64::consts::TAU / f64::from(self.ticks_per_rev)
    }

    /// Servo angle (rad) of a raw position.
    pub fn ticks_to_rad(&self, ticks: i32) -> f64 {
        f64::from(ticks - self.zero_tick) * self.rad_per_tick()
    }

    /// Nearest goal tick for a servo angle, clamped to `[min_tick, max_tick]`.
    /// A non-finite angle maps to the zero tick clamped into range; callers
    /// reject non-finite goals before this point.
    pub fn rad_to_ticks(&self, rad: f64) -> i32 {
        let lo = f64::from(self.min_tick);
        let hi = f64::from(self.max_tick);
        let t = if rad.is_finite() {
            (f64::from(self.zero_tick) + rad / self.rad_per_tick()).round()
        } else {
            f64::from(self.zero_tick)
        };
        t.clamp(lo, hi) as i32
    }

    /// Servo angular velocity (rad/s) of a raw velocity.
    pub fn raw_to_radps(&self, raw: i32) -> f64 {
        f64::from(raw) * self.velocity_unit_rpm * std::f64::consts::TAU / 60.0
    }

    /// Nearest raw velocity for rad/s (used by the emulator).
    pub fn radps_to_raw(&self, radps: f64) -> i32 {
        let v = radps * 60.0 / (self.velocity_unit_rpm * std::f64::consts::TAU);
        if v.is_finite() {
            v.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
        } else {
            0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_2048_is_zero_and_quarter_turn() {
        let s = TickScale::default();
        assert_eq!(s.ticks_to_rad(2048), 0.0);
        assert!((s.ticks_to_rad(3072) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(s.rad_to_ticks(0.0), 2048);
        assert_eq!(s.rad_to_ticks(-std::f64::consts::FRAC_PI_2), 1024);
        assert_eq!(s.rad_to_ticks(10.0), 4095);
        assert_eq!(s.rad_to_ticks(-10.0), 0);
        assert_eq!(s.rad_to_ticks(f64::NAN), 2048);
    }

    #[test]
    fn velocity_unit() {
        let s = TickScale::default();
        // 100 units = 22.9 rpm = 2.398 rad/s
        assert!((s.raw_to_radps(100) - 22.9 * std::f64::consts::TAU / 60.0).abs() < 1e-12);
        assert_eq!(s.radps_to_raw(s.raw_to_radps(-57)), -57);
    }
}
