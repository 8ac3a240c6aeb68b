//! An emulated bus of Dynamixel X-series servos on a pseudo-terminal.
//!
//! Each servo has a 256-byte control table. Ping, Read, Write, Sync Read and
//! Sync Write are served; Torque Enable (64) and Goal Position (116) drive
//! the [`ServoModel`]; Present Velocity (128) and Position (132) are
//! refreshed from it before every read. Servo angles follow the bus
//! convention: tick `zero_tick` (2048) is 0 rad.
//!
//! Two events of a real X-series servo can be injected, as the ROBOTIS
//! e-Manual describes them: a reboot ([`EmulatedDynamixelBus::reboot`]: the
//! RAM area back to its initial values, so Torque Enable (64) is 0 and the
//! servo goes limp where it is), and a hardware error
//! ([`EmulatedDynamixelBus::set_hardware_error`]: the bits land in Hardware
//! Error Status (70), Torque Enable is cleared to 0, every status packet
//! carries the alert bit 0x80, and Torque Enable cannot be set again until
//! a reboot).
//!
//! Operating Mode (11) and the other EEPROM fields (below 64) are written
//! only with torque off, as on a real servo (an access error otherwise).
//! In current-based position control (mode 5) the servo goes to its goal
//! with its current limited by Goal Current (102); Present Current (126,
//! units of `current_unit_ma`) is the cap while the shaft is blocked
//! against an obstacle ([`EmulatedDynamixelBus::set_jaw_block`]: an object
//! between a gripper's jaws) with its goal beyond it, a share of it while
//! it moves, and falls to 0 at rest. In position control the cap is the
//! Current Limit (38): a blocked servo stalls at full current.

use std::time::Duration;

use uam_servo_bus::dynamixel::packet::{code, encode_raw, status_error};
use uam_servo_bus::dynamixel::table::{self, TickScale};
use uam_servo_bus::dynamixel::{BROADCAST_ID, Decoder, Instruction, Packet};

use crate::emulator::{EmuServo, EmuState, Protocol, ServoEmulator, ServoSet};
use crate::error::{Error, Result};
use crate::model::{Faults, ServoModel};
use crate::pty::Clock;

/// Size of each emulated control table.
const TABLE_SIZE: usize = 256;
/// Status error: data range error (address or length out of the table).
const ERR_DATA_RANGE: u8 = 4;
/// Status error: instruction error (unsupported instruction).
const ERR_INSTRUCTION: u8 = 2;
/// Status error: access error (e.g. a write to the EEPROM area while
/// Torque Enable is 1).
const ERR_ACCESS: u8 = 7;
/// Current Limit (38) at start, units (the XM430-W350's 1193 = 3.2 A).
const CURRENT_LIMIT_UNITS: u16 = 1193;
/// While moving freely, a servo draws at most this share of its current
/// cap (friction and acceleration); only a blocked shaft reaches the cap.
const FREE_CURRENT_SHARE: f64 = 0.3;

/// Configuration of an emulated Dynamixel bus.
#[derive(Debug, Clone, PartialEq)]
pub struct DynamixelEmuConfig {
    /// Servo ids (default 1..=4).
    pub ids: Vec<u8>,
    /// Initial servo angles, rad (default all 0; shorter lists pad with 0).
    pub initial_positions_rad: Vec<f64>,
    /// Response time constant, s (default 0.05).
    pub tau_s: f64,
    /// Velocity cap, rad/s (default 5.0).
    pub max_velocity_radps: f64,
    /// Tick conversion (default X series).
    pub ticks: TickScale,
    /// Model number reported by ping (default XL430-W250).
    pub model_number: u16,
    /// How time advances.
    pub clock: Clock,
    /// When set, answers are delayed by the time the request and answer
    /// bytes take on a wire of this baud rate (10 bits per byte); a pty
    /// itself moves bytes as fast as the CPU does.
    pub wire_baud: Option<u32>,
    /// mA per unit of Goal Current (102) and Present Current (126)
    /// (default the XM430's 2.69).
    pub current_unit_ma: f64,
}

impl Default for DynamixelEmuConfig {
    fn default() -> Self {
        Self {
            ids: vec![1, 2, 3, 4],
            initial_positions_rad: Vec::new(),
            tau_s: 0.05,
            max_velocity_radps: 5.0,
            ticks: TickScale::default(),
            model_number: table::MODEL_XL430_W250,
            clock: Clock::default(),
            wire_baud: None,
            current_unit_ma: table::CURRENT_UNIT_MA_XM430,
        }
    }
}

/// The bus-wide settings the servos share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DxlBus {
    ticks: TickScale,
    current_unit_ma: f64,
}

/// Control table of one emulated servo.
pub type ControlTable = [u8; TABLE_SIZE];

/// The Dynamixel Protocol 2.0 part of an emulated bus: a packet stream
/// decoder on a serial pty, and the wire time of the bytes at `wire_baud`.
#[derive(Debug)]
pub struct Dynamixel {
    decoder: Decoder,
    wire_baud: Option<u32>,
    wire_bytes: usize,
}

/// An emulated bus of Dynamixel X-series servos on a pty.
pub type EmulatedDynamixelBus = ServoEmulator<Dynamixel>;

type DxlServo = EmuServo<ControlTable>;
type DxlState = EmuState<Dynamixel>;

impl Protocol for Dynamixel {
    type Config = DynamixelEmuConfig;
    type Servo = ControlTable;
    type Bus = DxlBus;
    const NOISE_SEED: u64 = 0x9E37_79B9_7F4A_7C15;

    fn servo_set(cfg: &DynamixelEmuConfig) -> ServoSet<'_> {
        ServoSet {
            ids: &cfg.ids,
            initial_positions_rad: &cfg.initial_positions_rad,
            tau_s: cfg.tau_s,
            max_velocity_radps: cfg.max_velocity_radps,
            clock: cfg.clock,
        }
    }

    fn open(cfg: &DynamixelEmuConfig) -> Result<(Self, DxlBus)> {
        if !(cfg.current_unit_ma.is_finite() && cfg.current_unit_ma > 0.0) {
            return Err(Error::Config("current_unit_ma must be positive".into()));
        }
        if cfg.ids.is_empty() || cfg.ids.contains(&BROADCAST_ID) {
            return Err(Error::Config(
                "emulated ids must be non-empty and not 0xFE".into(),
            ));
        }
        let proto = Self {
            decoder: Decoder::new(),
            wire_baud: cfg.wire_baud,
            wire_bytes: 0,
        };
        Ok((
            proto,
            DxlBus {
                ticks: cfg.ticks,
                current_unit_ma: cfg.current_unit_ma,
            },
        ))
    }

    fn servo(cfg: &DynamixelEmuConfig, bus: &DxlBus, id: u8, m: &ServoModel) -> ControlTable {
        let ticks = &bus.ticks;
        let mut t = [0u8; TABLE_SIZE];
        t[..2].copy_from_slice(&cfg.model_number.to_le_bytes());
        t[usize::from(table::FIRMWARE_VERSION)] = 46;
        t[usize::from(table::ID)] = id;
        t[usize::from(table::OPERATING_MODE)] = table::MODE_POSITION;
        let c = usize::from(table::CURRENT_LIMIT);
        t[c..c + 2].copy_from_slice(&CURRENT_LIMIT_UNITS.to_le_bytes());
        init_ram(&mut t, ticks, m);
        refresh(&mut t, m, bus);
        t
    }

    fn on_input(&mut self, bytes: &[u8], st: &mut DxlState, out: &mut Vec<u8>) {
        let before = out.len();
        self.decoder.push(bytes);
        while let Some(r) = self.decoder.next_packet() {
            match r {
                Ok(Packet::Instruction { id, instruction }) => {
                    st.counters.requests += 1;
                    serve(st, id, &instruction, out);
                }
                // Status packets from other devices are not for us.
                Ok(Packet::Status(_)) => {}
                Err(_) => st.counters.bad_input += 1,
            }
        }
        self.wire_bytes += bytes.len() + out.len() - before;
    }

    fn take_wire_time(&mut self) -> Duration {
        let bytes = std::mem::take(&mut self.wire_bytes);
        match self.wire_baud {
            Some(b) if b > 0 => Duration::from_secs_f64(bytes as f64 * 10.0 / f64::from(b)),
            _ => Duration::ZERO,
        }
    }
}

/// The RAM fields a servo starts (and reboots) with beside zeros: Goal
/// Position where the shaft is, Goal Current = Current Limit.
fn init_ram(t: &mut ControlTable, ticks: &TickScale, m: &ServoModel) {
    let g = usize::from(table::GOAL_POSITION);
    t[g..g + 4].copy_from_slice(&ticks.rad_to_ticks(m.position_rad).to_le_bytes());
    let c = usize::from(table::CURRENT_LIMIT);
    let gc = usize::from(table::GOAL_CURRENT);
    let limit = [t[c], t[c + 1]];
    t[gc..gc + 2].copy_from_slice(&limit);
}

fn current_units(t: &ControlTable, m: &ServoModel, unit_ma: f64) -> i16 {
    (current_ma(t, m, unit_ma) / unit_ma)
        .round()
        .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

fn read_i16(t: &ControlTable, address: u16) -> i16 {
    let a = usize::from(address);
    i16::from_le_bytes([t[a], t[a + 1]])
}

/// The current a servo draws, mA: its cap (Goal Current in mode 5, else
/// Current Limit) while blocked with its goal beyond the obstacle, a share
/// of it while the shaft moves, none at rest or with torque off.
fn current_ma(t: &ControlTable, m: &ServoModel, unit_ma: f64) -> f64 {
    if !m.enabled {
        return 0.0;
    }
    let limit = f64::from(read_i16(t, table::CURRENT_LIMIT).max(0));
    let mode5 = t[usize::from(table::OPERATING_MODE)] == table::MODE_CURRENT_BASED_POSITION;
    let cap_units = if mode5 {
        f64::from(read_i16(t, table::GOAL_CURRENT)).abs().min(limit)
    } else {
        limit
    };
    let cap = cap_units * unit_ma;
    let err = m.goal_rad - m.position_rad;
    if m.blocked {
        cap * err.signum()
    } else {
        // Proportional to the shaft's speed, up to the free share.
        let share = (m.velocity_radps.abs() / m.max_velocity_radps.abs().max(1e-9)).min(1.0);
        FREE_CURRENT_SHARE * cap * share * err.signum()
    }
}

/// Present Position, Velocity, Current and Torque Enable from the model.
fn refresh(table: &mut ControlTable, m: &ServoModel, bus: &DxlBus) {
    let t = &bus.ticks;
    let pos = f64::from(t.zero_tick) + m.position_rad / t.rad_per_tick();
    let pos = pos.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
    let vel = t.radps_to_raw(m.velocity_radps);
    let p = usize::from(table::PRESENT_POSITION);
    let v = usize::from(table::PRESENT_VELOCITY);
    table[p..p + 4].copy_from_slice(&pos.to_le_bytes());
    table[v..v + 4].copy_from_slice(&vel.to_le_bytes());
    table[usize::from(table::TORQUE_ENABLE)] = u8::from(m.enabled);
    let units = current_units(table, m, bus.current_unit_ma);
    let c = usize::from(table::PRESENT_CURRENT);
    table[c..c + 2].copy_from_slice(&units.to_le_bytes());
}

/// Writes `data` at `address`; the status error of the answer (0 when written).
fn write_table(s: &mut DxlServo, bus: &DxlBus, address: u16, data: &[u8]) -> u8 {
    let t = &bus.ticks;
    let a = usize::from(address);
    let Some(end) = a.checked_add(data.len()).filter(|&e| e <= TABLE_SIZE) else {
        return ERR_DATA_RANGE;
    };
    if a < RAM_START && s.model.enabled {
        // The EEPROM area only with torque off.
        return ERR_ACCESS;
    }
    let tbl = &mut s.proto;
    let hw = tbl[usize::from(table::HARDWARE_ERROR_STATUS)];
    let shutdown = hw != 0;
    tbl[a..end].copy_from_slice(data);
    // Read-only.
    tbl[usize::from(table::HARDWARE_ERROR_STATUS)] = hw;
    if shutdown {
        // Only a reboot sets Torque Enable again after a shutdown.
        tbl[usize::from(table::TORQUE_ENABLE)] = 0;
    }
    let covers = |x: u16, len: usize| a < usize::from(x) + len && usize::from(x) < end;
    if covers(table::TORQUE_ENABLE, 1) {
        s.model.enabled = tbl[usize::from(table::TORQUE_ENABLE)] != 0;
    }
    if covers(table::GOAL_POSITION, 4) {
        let g = usize::from(table::GOAL_POSITION);
        let ticks = i32::from_le_bytes([tbl[g], tbl[g + 1], tbl[g + 2], tbl[g + 3]]);
        s.model.goal_rad = t.ticks_to_rad(ticks);
    }
    0
}

fn read_table(s: &mut DxlServo, bus: &DxlBus, address: u16, length: u16) -> Option<Vec<u8>> {
    refresh(&mut s.proto, &s.model, bus);
    let a = usize::from(address);
    let end = a + usize::from(length);
    (end <= TABLE_SIZE).then(|| s.proto[a..end].to_vec())
}

/// Appends servo `id`'s answer, applying its faults.
fn answer(st: &mut DxlState, id: u8, error: u8, params: &[u8], out: &mut Vec<u8>) {
    let Some(s) = st.servo(id) else {
        return;
    };
    let (n, f) = s.next_answer();
    let alert = if s.proto[usize::from(table::HARDWARE_ERROR_STATUS)] != 0 {
        status_error::ALERT
    } else {
        0
    };
    let error = error | alert;
    if Faults::hits(f.garbage_every, n) {
        for _ in 0..f.garbage_len {
            out.push(st.noise.next_byte());
        }
        st.counters.garbage_bursts += 1;
    }
    let start = out.len();
    let mut p = Vec::with_capacity(params.len() + 1);
    p.push(error);
    p.extend_from_slice(params);
    if encode_raw(id, code::STATUS, &p, out).is_err() {
        return;
    }
    if Faults::hits(f.corrupt_every, n) && out.len() > start {
        if let Some(last) = out.last_mut() {
            *last ^= 0x5A;
        }
        st.counters.corrupted += 1;
    }
    st.counters.replies += 1;
}

/// Ids a request to `id` addresses: every servo for a broadcast.
fn targets(st: &DxlState, id: u8) -> Vec<u8> {
    if id == BROADCAST_ID {
        st.servos.iter().map(|s| s.id).collect()
    } else {
        vec![id]
    }
}

fn serve(st: &mut DxlState, id: u8, inst: &Instruction, out: &mut Vec<u8>) {
    let t = st.bus;
    let live = |st: &mut DxlState, id: u8| st.servo(id).is_some_and(|s| !s.faults.silent);
    match inst {
        Instruction::Ping => {
            for i in targets(st, id) {
                if live(st, i)
                    && let Some(s) = st.servo(i)
                {
                    let info = [
                        s.proto[0],
                        s.proto[1],
                        s.proto[usize::from(table::FIRMWARE_VERSION)],
                    ];
                    answer(st, i, 0, &info, out);
                }
            }
        }
        Instruction::Read { address, length } if id != BROADCAST_ID => {
            if !live(st, id) {
                return;
            }
            let data = st
                .servo(id)
                .and_then(|s| read_table(s, &t, *address, *length));
            match data {
                Some(d) => answer(st, id, 0, &d, out),
                None => answer(st, id, ERR_DATA_RANGE, &[], out),
            }
        }
        Instruction::Write { address, data } => {
            for i in targets(st, id) {
                if !live(st, i) {
                    continue;
                }
                let err = st
                    .servo(i)
                    .map_or(ERR_DATA_RANGE, |s| write_table(s, &t, *address, data));
                if id != BROADCAST_ID {
                    answer(st, i, err, &[], out);
                }
            }
        }
        Instruction::SyncRead {
            address,
            length,
            ids,
        } => {
            for &i in ids {
                if !live(st, i) {
                    continue;
                }
                match st
                    .servo(i)
                    .and_then(|s| read_table(s, &t, *address, *length))
                {
                    Some(d) => answer(st, i, 0, &d, out),
                    None => answer(st, i, ERR_DATA_RANGE, &[], out),
                }
            }
        }
        Instruction::SyncWrite {
            address, entries, ..
        } => {
            if *address == table::GOAL_POSITION {
                st.note_goal_write();
            }
            for e in entries {
                if live(st, e.id)
                    && let Some(s) = st.servo(e.id)
                {
                    write_table(s, &t, *address, &e.data);
                }
            }
        }
        _ => {
            if id != BROADCAST_ID && live(st, id) {
                answer(st, id, ERR_INSTRUCTION, &[], out);
            }
        }
    }
}

/// First address of the RAM area of an X-series control table.
const RAM_START: usize = 64;

/// A reboot of servo `id` on the bus state (see [`EmulatedDynamixelBus::reboot`]).
fn reboot_servo(st: &mut DxlState, id: u8) {
    let bus = st.bus;
    if let Some(s) = st.servo(id) {
        s.model.enabled = false;
        s.model.goal_rad = s.model.position_rad;
        s.model.velocity_radps = 0.0;
        s.proto[RAM_START..].fill(0);
        init_ram(&mut s.proto, &bus.ticks, &s.model);
        refresh(&mut s.proto, &s.model, &bus);
    }
}

/// The Dynamixel-only events of an X-series servo.
impl ServoEmulator<Dynamixel> {
    /// Reboots servo `id` (a brown-out): the RAM area (address 64 on) takes
    /// its initial values, so torque is off, Hardware Error Status is 0, the
    /// LED, profiles and bus watchdog are cleared and Goal Position is where
    /// the shaft is; the shaft stays where it was. The EEPROM area (id,
    /// operating mode, limits) is kept.
    pub fn reboot(&self, id: u8) {
        reboot_servo(&mut self.state(), id);
    }

    /// Puts an obstacle on servo `id`'s travel at `at_rad` (servo angle,
    /// rad), or removes it (`None`): an object between a gripper's jaws.
    /// Coming from where the shaft is now, it stops there with its goal
    /// beyond and then draws its current cap (Goal Current in mode 5).
    pub fn set_jaw_block(&self, id: u8, at_rad: Option<f64>) {
        if let Some(s) = self.state().servo(id) {
            s.model.set_block(at_rad);
        }
    }

    /// Present Current of servo `id` as the emulator would answer it now, mA.
    pub fn current_ma(&self, id: u8) -> Option<f64> {
        let mut st = self.state();
        let unit = st.bus.current_unit_ma;
        st.servo(id)
            .map(|s| f64::from(current_units(&s.proto, &s.model, unit)) * unit)
    }

    /// Reads `length` bytes at `address` of servo `id`'s control table as
    /// a servo would answer them now (e.g. Operating Mode 11, Goal Current 102).
    pub fn read_register(&self, id: u8, address: u16, length: u16) -> Option<Vec<u8>> {
        let mut st = self.state();
        let bus = st.bus;
        st.servo(id)
            .and_then(|s| read_table(s, &bus, address, length))
    }

    /// Raises hardware error `bits` (Hardware Error Status, e.g. 0x20
    /// overload) on servo `id`: it shuts down (torque off, alert bit in
    /// every status packet) until [`EmulatedDynamixelBus::reboot`].
    pub fn set_hardware_error(&self, id: u8, bits: u8) {
        if let Some(s) = self.state().servo(id) {
            s.proto[usize::from(table::HARDWARE_ERROR_STATUS)] = bits;
            if bits != 0 {
                s.model.enabled = false;
                s.proto[usize::from(table::TORQUE_ENABLE)] = 0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::emulator::initial_state;
    use proptest::prelude::*;

    fn device() -> (Dynamixel, DxlState) {
        initial_state(&DynamixelEmuConfig::default()).unwrap()
    }

    fn answers(out: &[u8]) -> Vec<Packet> {
        let mut d = Decoder::new();
        d.push(out);
        std::iter::from_fn(|| d.next_packet())
            .filter_map(|r| r.ok())
            .collect()
    }

    #[test]
    fn out_of_table_read_is_a_data_range_error() {
        let (mut dev, mut st) = device();
        let req = Packet::Instruction {
            id: 2,
            instruction: Instruction::Read {
                address: 250,
                length: 10,
            },
        };
        let mut out = Vec::new();
        dev.on_input(&req.encode().unwrap(), &mut st, &mut out);
        match answers(&out).as_slice() {
            [Packet::Status(s)] => assert_eq!((s.id, s.error), (2, ERR_DATA_RANGE)),
            other => panic!("{other:?}"),
        }
    }

    fn write(dev: &mut Dynamixel, st: &mut DxlState, id: u8, address: u16, data: &[u8]) {
        let req = Packet::Instruction {
            id,
            instruction: Instruction::Write {
                address,
                data: data.to_vec(),
            },
        };
        let mut out = Vec::new();
        dev.on_input(&req.encode().unwrap(), st, &mut out);
    }

    fn read(dev: &mut Dynamixel, st: &mut DxlState, id: u8, address: u16, length: u16) -> Vec<u8> {
        let req = Packet::Instruction {
            id,
            instruction: Instruction::Read { address, length },
        };
        let mut out = Vec::new();
        dev.on_input(&req.encode().unwrap(), st, &mut out);
        match answers(&out).as_slice() {
            [Packet::Status(s)] => s.params.clone(),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_reboot_resets_the_ram_area_and_keeps_the_eeprom_and_the_shaft() {
        let (mut dev, mut st) = device();
        let t = st.bus.ticks;
        write(&mut dev, &mut st, 3, table::TORQUE_ENABLE, &[1]);
        write(&mut dev, &mut st, 3, table::LED, &[1]);
        // Profile Velocity (112), then a goal the shaft moves towards.
        write(&mut dev, &mut st, 3, 112, &50u32.to_le_bytes());
        let goal = t.rad_to_ticks(0.5).to_le_bytes();
        write(&mut dev, &mut st, 3, table::GOAL_POSITION, &goal);
        st.advance(0.05);
        let q = st.servos[2].model.position_rad;
        assert!(q > 0.05, "{q}");
        reboot_servo(&mut st, 3);
        assert_eq!(read(&mut dev, &mut st, 3, table::TORQUE_ENABLE, 1), [0]);
        assert_eq!(read(&mut dev, &mut st, 3, table::LED, 1), [0]);
        assert_eq!(
            read(&mut dev, &mut st, 3, table::HARDWARE_ERROR_STATUS, 1),
            [0]
        );
        assert_eq!(read(&mut dev, &mut st, 3, 112, 4), [0; 4]);
        let g = read(&mut dev, &mut st, 3, table::GOAL_POSITION, 4);
        let p = read(&mut dev, &mut st, 3, table::PRESENT_POSITION, 4);
        assert_eq!(g, p, "goal = present position");
        assert_eq!(read(&mut dev, &mut st, 3, table::ID, 1), [3]);
        assert_eq!(read(&mut dev, &mut st, 3, table::OPERATING_MODE, 1), [3]);
        // Limp where it stood.
        st.advance(0.05);
        assert_eq!(st.servos[2].model.position_rad, q);
    }

    fn status_error(
        dev: &mut Dynamixel,
        st: &mut DxlState,
        id: u8,
        address: u16,
        data: &[u8],
    ) -> u8 {
        let req = Packet::Instruction {
            id,
            instruction: Instruction::Write {
                address,
                data: data.to_vec(),
            },
        };
        let mut out = Vec::new();
        dev.on_input(&req.encode().unwrap(), st, &mut out);
        match answers(&out).as_slice() {
            [Packet::Status(s)] => s.error,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn mode_5_is_written_with_torque_off_and_a_blocked_jaw_draws_goal_current() {
        let (mut dev, mut st) = device();
        let t = st.bus.ticks;
        let unit = st.bus.current_unit_ma;
        write(&mut dev, &mut st, 4, table::TORQUE_ENABLE, &[1]);
        // EEPROM with torque on: an access error, the mode stays 3.
        let mode5 = [table::MODE_CURRENT_BASED_POSITION];
        assert_eq!(
            status_error(&mut dev, &mut st, 4, table::OPERATING_MODE, &mode5),
            ERR_ACCESS
        );
        assert_eq!(read(&mut dev, &mut st, 4, table::OPERATING_MODE, 1), [3]);
        write(&mut dev, &mut st, 4, table::TORQUE_ENABLE, &[0]);
        assert_eq!(
            status_error(&mut dev, &mut st, 4, table::OPERATING_MODE, &mode5),
            0
        );
        // Goal Current starts at the Current Limit; 112 units (301 mA) now.
        assert_eq!(
            read(&mut dev, &mut st, 4, table::GOAL_CURRENT, 2),
            CURRENT_LIMIT_UNITS.to_le_bytes()
        );
        write(
            &mut dev,
            &mut st,
            4,
            table::GOAL_CURRENT,
            &112i16.to_le_bytes(),
        );
        write(&mut dev, &mut st, 4, table::TORQUE_ENABLE, &[1]);
        // The object sits at 0.6 rad; the goal is 1.2 rad.
        st.servos[3].model.set_block(Some(0.6));
        write(
            &mut dev,
            &mut st,
            4,
            table::GOAL_POSITION,
            &t.rad_to_ticks(1.2).to_le_bytes(),
        );
        let mut max_free = 0.0f64;
        for _ in 0..100 {
            st.advance(0.01);
            let c = read(&mut dev, &mut st, 4, table::PRESENT_CURRENT, 2);
            let ma = f64::from(i16::from_le_bytes([c[0], c[1]])) * unit;
            if !st.servos[3].model.blocked {
                max_free = max_free.max(ma.abs());
            }
        }
        let m = st.servos[3].model;
        assert!(m.blocked && (m.position_rad - 0.6).abs() < 1e-12, "{m:?}");
        let c = read(&mut dev, &mut st, 4, table::PRESENT_CURRENT, 2);
        assert_eq!(
            i16::from_le_bytes([c[0], c[1]]),
            112,
            "the cap, not the 1193 of a stall"
        );
        assert!(
            max_free > 0.0 && max_free <= FREE_CURRENT_SHARE * 112.0 * unit + unit,
            "{max_free}"
        );
        // Opening moves it away freely; at rest it draws nothing.
        write(
            &mut dev,
            &mut st,
            4,
            table::GOAL_POSITION,
            &t.rad_to_ticks(0.0).to_le_bytes(),
        );
        for _ in 0..200 {
            st.advance(0.01);
        }
        assert!(st.servos[3].model.position_rad.abs() < 0.01);
        assert_eq!(
            read(&mut dev, &mut st, 4, table::PRESENT_CURRENT, 2),
            [0, 0]
        );
        // In position control a blocked servo stalls at its Current Limit.
        write(&mut dev, &mut st, 2, table::TORQUE_ENABLE, &[1]);
        st.servos[1].model.set_block(Some(0.3));
        write(
            &mut dev,
            &mut st,
            2,
            table::GOAL_POSITION,
            &t.rad_to_ticks(1.0).to_le_bytes(),
        );
        for _ in 0..100 {
            st.advance(0.01);
        }
        let c = read(&mut dev, &mut st, 2, table::PRESENT_CURRENT, 2);
        assert_eq!(i16::from_le_bytes([c[0], c[1]]) as u16, CURRENT_LIMIT_UNITS);
    }

    #[test]
    fn broadcast_ping_answers_in_id_order() {
        let (mut dev, mut st) = device();
        let req = Packet::Instruction {
            id: BROADCAST_ID,
            instruction: Instruction::Ping,
        };
        let mut out = Vec::new();
        dev.on_input(&req.encode().unwrap(), &mut st, &mut out);
        let ids: Vec<u8> = answers(&out)
            .iter()
            .filter_map(|p| match p {
                Packet::Status(s) => Some(s.id),
                _ => None,
            })
            .collect();
        assert_eq!(ids, vec![1, 2, 3, 4]);
    }

    proptest! {
        #[test]
        fn any_input_is_survived(chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..64), 0..6),
                                 addr: u16, len: u16, data in prop::collection::vec(any::<u8>(), 0..12), id: u8) {
            let (mut dev, mut st) = device();
            let mut out = Vec::new();
            for c in &chunks {
                dev.on_input(c, &mut st, &mut out);
            }
            for inst in [
                Instruction::Read { address: addr, length: len },
                Instruction::Write { address: addr, data: data.clone() },
                Instruction::SyncRead { address: addr, length: len, ids: data.clone() },
                Instruction::Other { code: 0x08, params: data.clone() },
            ] {
                let p = Packet::Instruction { id, instruction: inst };
                dev.on_input(&p.encode().unwrap(), &mut st, &mut out);
            }
            st.advance(0.01);
            prop_assert!(st.servos.iter().all(|s| s.model.position_rad.is_finite()));
        }
    }
}
