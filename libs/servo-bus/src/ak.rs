//! CubeMars AK-series MIT-mode frames (the payloads; any CAN transport carries them).
//!
//! - Special commands (8 bytes): enter motor mode `FF×7 FC`, exit `FF×7 FD`,
//!   set zero `FF×7 FE`, sent on the motor's standard id.
//! - Command (8 bytes, big-endian bit fields): p 16, v 12, kp 12, kd 12, t 12.
//! - Reply on the master id: byte 0 motor id, then p 16, v 12, current 12
//!   (6 bytes; newer firmware appends temperature and an error code).
//!
//! Each field maps a physical range linearly onto its integer code:
//! `u = round((x − min)(2^bits − 1)/(max − min))`, with `x` clamped to the range.
//! The reply's current field uses the torque range `t` (as the firmware does).

use crate::error::{Error, Result};

/// Default master (host) CAN id the motors reply on.
pub const DEFAULT_MASTER_ID: u16 = 0;

/// A closed interval `[min, max]` of a physical quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower end.
    pub min: f64,
    /// Upper end (greater than `min`).
    pub max: f64,
}

impl Range {
    /// `[min, max]`.
    pub const fn new(min: f64, max: f64) -> Self {
        Self { min, max }
    }
}

/// The model's field ranges (from configuration; the default is the AK80-9).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MitRanges {
    /// Position, rad.
    pub p: Range,
    /// Velocity, rad/s.
    pub v: Range,
    /// Position gain.
    pub kp: Range,
    /// Velocity gain.
    pub kd: Range,
    /// Torque, N·m (also scales the reply's current field).
    pub t: Range,
}

impl MitRanges {
    /// AK80-9: p ±12.5 rad, v ±50 rad/s, kp 0..500, kd 0..5, t ±18 N·m.
    pub const AK80_9: MitRanges = MitRanges {
        p: Range::new(-12.5, 12.5),
        v: Range::new(-50.0, 50.0),
        kp: Range::new(0.0, 500.0),
        kd: Range::new(0.0, 5.0),
        t: Range::new(-18.0, 18.0),
    };

    /// Checks that every range is finite and non-empty.
    pub fn validate(&self) -> Result<()> {
        for (name, r) in [
            ("p", self.p),
            ("v", self.v),
            ("kp", self.kp),
            ("kd", self.kd),
            ("t", self.t),
        ] {
            if !(r.min.is_finite() && r.max.is_finite() && r.max > r.min) {
                return Err(Error::Config(format!(
                    "MIT range {name} must be finite with max > min, got [{}, {}]",
                    r.min, r.max
                )));
            }
        }
        Ok(())
    }
}

impl Default for MitRanges {
    fn default() -> Self {
        Self::AK80_9
    }
}

/// Maps `x` (clamped to `r`) onto a `bits`-wide code, rounding to nearest.
pub fn float_to_uint(x: f64, r: Range, bits: u32) -> u16 {
    let top = f64::from((1u32 << bits) - 1);
    let x = if x.is_nan() {
        r.min
    } else {
        x.clamp(r.min, r.max)
    };
    ((x - r.min) * top / (r.max - r.min))
        .round()
        .clamp(0.0, top) as u16
}

/// Maps a `bits`-wide code back onto `r`.
pub fn uint_to_float(u: u16, r: Range, bits: u32) -> f64 {
    let top = f64::from((1u32 << bits) - 1);
    r.min + f64::from(u) * (r.max - r.min) / top
}

/// A special (mode) command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MitSpecial {
    /// Enter MIT motor mode (`FF×7 FC`).
    Enter,
    /// Exit motor mode (`FF×7 FD`).
    Exit,
    /// Set the current position as zero (`FF×7 FE`).
    Zero,
}

impl MitSpecial {
    /// The 8 data bytes.
    pub fn encode(self) -> [u8; 8] {
        let last = match self {
            MitSpecial::Enter => 0xFC,
            MitSpecial::Exit => 0xFD,
            MitSpecial::Zero => 0xFE,
        };
        [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, last]
    }

    fn decode(data: &[u8]) -> Option<Self> {
        if data.len() != 8 || data[..7] != [0xFF; 7] {
            return None;
        }
        match data[7] {
            0xFC => Some(MitSpecial::Enter),
            0xFD => Some(MitSpecial::Exit),
            0xFE => Some(MitSpecial::Zero),
            _ => None,
        }
    }
}

/// A command's integer codes (p 16 bits, the others 12 bits; higher bits are masked off).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MitCommandRaw {
    /// Position code.
    pub p: u16,
    /// Velocity code.
    pub v: u16,
    /// kp code.
    pub kp: u16,
    /// kd code.
    pub kd: u16,
    /// Torque code.
    pub t: u16,
}

impl MitCommandRaw {
    /// Packs into the 8 data bytes.
    pub fn pack(&self) -> [u8; 8] {
        let (v, kp, kd, t) = (
            self.v & 0xFFF,
            self.kp & 0xFFF,
            self.kd & 0xFFF,
            self.t & 0xFFF,
        );
        [
            (self.p >> 8) as u8,
            self.p as u8,
            (v >> 4) as u8,
            (((v & 0xF) << 4) | (kp >> 8)) as u8,
            kp as u8,
            (kd >> 4) as u8,
            (((kd & 0xF) << 4) | (t >> 8)) as u8,
            t as u8,
        ]
    }

    /// Unpacks 8 data bytes (special frames are not recognised here; see [`decode_request`]).
    pub fn unpack(d: &[u8]) -> Result<Self> {
        let d: &[u8; 8] = d
            .try_into()
            .map_err(|_| Error::Malformed("MIT command must be 8 bytes"))?;
        let b = |i: usize| u16::from(d[i]);
        Ok(Self {
            p: (b(0) << 8) | b(1),
            v: (b(2) << 4) | (b(3) >> 4),
            kp: ((b(3) & 0xF) << 8) | b(4),
            kd: (b(5) << 4) | (b(6) >> 4),
            t: ((b(6) & 0xF) << 8) | b(7),
        })
    }

    /// Physical values of the codes.
    pub fn to_command(&self, r: &MitRanges) -> MitCommand {
        MitCommand {
            p_rad: uint_to_float(self.p, r.p, 16),
            v_radps: uint_to_float(self.v & 0xFFF, r.v, 12),
            kp: uint_to_float(self.kp & 0xFFF, r.kp, 12),
            kd: uint_to_float(self.kd & 0xFFF, r.kd, 12),
            t_nm: uint_to_float(self.t & 0xFFF, r.t, 12),
        }
    }
}

/// A command in physical units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MitCommand {
    /// Position goal, rad.
    pub p_rad: f64,
    /// Velocity goal (feed-forward), rad/s.
    pub v_radps: f64,
    /// Position gain.
    pub kp: f64,
    /// Velocity gain.
    pub kd: f64,
    /// Feed-forward torque, N·m.
    pub t_nm: f64,
}

impl MitCommand {
    /// Zero gains and zero torque: a frame that moves nothing and still asks
    /// the motor for its state.
    pub const IDLE: MitCommand = MitCommand {
        p_rad: 0.0,
        v_radps: 0.0,
        kp: 0.0,
        kd: 0.0,
        t_nm: 0.0,
    };

    /// Integer codes, each value clamped to its range. Non-finite values are
    /// rejected. The one code word that would read as a special frame
    /// (all fields at their maximum, torque code 0xFFC..=0xFFE) gets kd one
    /// code lower, so a command can never be mistaken for a mode change.
    pub fn to_raw(&self, r: &MitRanges) -> Result<MitCommandRaw> {
        let vals = [self.p_rad, self.v_radps, self.kp, self.kd, self.t_nm];
        if vals.iter().any(|x| !x.is_finite()) {
            return Err(Error::NonFinite("MIT command"));
        }
        let mut raw = MitCommandRaw {
            p: float_to_uint(self.p_rad, r.p, 16),
            v: float_to_uint(self.v_radps, r.v, 12),
            kp: float_to_uint(self.kp, r.kp, 12),
            kd: float_to_uint(self.kd, r.kd, 12),
            t: float_to_uint(self.t_nm, r.t, 12),
        };
        if MitSpecial::decode(&raw.pack()).is_some() {
            raw.kd -= 1;
        }
        Ok(raw)
    }

    /// Packs into the 8 data bytes.
    pub fn encode(&self, r: &MitRanges) -> Result<[u8; 8]> {
        Ok(self.to_raw(r)?.pack())
    }
}

/// What a motor can receive on its id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MitRequest {
    /// A mode command.
    Special(MitSpecial),
    /// A control command.
    Command(MitCommandRaw),
}

/// Decodes a frame received by a motor.
pub fn decode_request(data: &[u8]) -> Result<MitRequest> {
    if let Some(s) = MitSpecial::decode(data) {
        return Ok(MitRequest::Special(s));
    }
    MitCommandRaw::unpack(data).map(MitRequest::Command)
}

/// A reply's integer codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MitReplyRaw {
    /// The answering motor's id (byte 0).
    pub motor_id: u8,
    /// Position code (16 bits).
    pub p: u16,
    /// Velocity code (12 bits).
    pub v: u16,
    /// Current code (12 bits).
    pub i: u16,
    /// Optional byte 6: temperature, °C (newer firmware).
    pub temperature: Option<u8>,
    /// Optional byte 7: error code (newer firmware; needs `temperature`).
    pub error: Option<u8>,
}

impl MitReplyRaw {
    /// Packs into 6, 7 or 8 data bytes.
    pub fn pack(&self) -> Vec<u8> {
        let (v, i) = (self.v & 0xFFF, self.i & 0xFFF);
        let mut d = vec![
            self.motor_id,
            (self.p >> 8) as u8,
            self.p as u8,
            (v >> 4) as u8,
            (((v & 0xF) << 4) | (i >> 8)) as u8,
            i as u8,
        ];
        if let Some(t) = self.temperature {
            d.push(t);
            if let Some(e) = self.error {
                d.push(e);
            }
        }
        d
    }

    /// Unpacks 6 to 8 data bytes.
    pub fn unpack(d: &[u8]) -> Result<Self> {
        if !(6..=8).contains(&d.len()) {
            return Err(Error::Malformed("MIT reply must be 6 to 8 bytes"));
        }
        let b = |i: usize| u16::from(d[i]);
        Ok(Self {
            motor_id: d[0],
            p: (b(1) << 8) | b(2),
            v: (b(3) << 4) | (b(4) >> 4),
            i: ((b(4) & 0xF) << 8) | b(5),
            temperature: d.get(6).copied(),
            error: d.get(7).copied(),
        })
    }

    /// Physical values.
    pub fn to_reply(&self, r: &MitRanges) -> MitReply {
        MitReply {
            motor_id: self.motor_id,
            position_rad: uint_to_float(self.p, r.p, 16),
            velocity_radps: uint_to_float(self.v & 0xFFF, r.v, 12),
            current: uint_to_float(self.i & 0xFFF, r.t, 12),
        }
    }
}

/// A reply in physical units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MitReply {
    /// The answering motor.
    pub motor_id: u8,
    /// Position, rad.
    pub position_rad: f64,
    /// Velocity, rad/s.
    pub velocity_radps: f64,
    /// Current field, scaled with the torque range.
    pub current: f64,
}

impl MitReply {
    /// Integer codes (values clamped to the ranges; NaN maps to the range minimum).
    pub fn to_raw(&self, r: &MitRanges) -> MitReplyRaw {
        MitReplyRaw {
            motor_id: self.motor_id,
            p: float_to_uint(self.position_rad, r.p, 16),
            v: float_to_uint(self.velocity_radps, r.v, 12),
            i: float_to_uint(self.current, r.t, 12),
            temperature: None,
            error: None,
        }
    }
}

#[cfg(test)]
mod tests;
