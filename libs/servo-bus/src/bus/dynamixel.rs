//! Dynamixel X-series servos on a Protocol 2.0 serial bus.
//!
//! One cycle is a Sync Write of Goal Position (116, no reply) and a Sync
//! Read of Present Velocity + Position (128..136). Answers with a bad CRC or
//! an instruction error are counted, and the servos concerned are asked
//! again within the same cycle (`retries`). A servo that keeps missing is
//! flagged silent and then only probed now and then, so that the others
//! keep their cycle time. Goals go only to the servos that answered the
//! last read (or the start).
//!
//! Bringing a servo up ([`ServoBus::start`], [`ServoBus::power_up`]) reads
//! its Present Position (132), writes it as its Goal Position (116) and only
//! then sets Torque Enable (64), so that it never moves on power-up.
//! [`ServoBus::check_servo`] reads Torque Enable (64) and Hardware Error
//! Status (70) back: an X-series servo that rebooted (brown-out) comes back
//! with torque off and no hardware error; one that shut down on a hardware
//! error has torque off, a non-zero status at 70, and the alert bit (0x80)
//! in the error byte of every status packet; only a reboot clears it.

use std::time::Instant;

use super::{
    BusStats, GripperConfig, GripperReading, JointMapping, JointReading, RetryPolicy, ServoBus,
    ServoCheck, account_cycle, check_goals, default_joints, due_joints_into, validate_joints,
};
use crate::dynamixel::packet::{code, encode_raw, status_error};
use crate::dynamixel::table::{self, TickScale};
use crate::dynamixel::{BROADCAST_ID, Decoder};
use crate::error::{Error, Result};
use crate::transport::{SerialConfig, SerialLink};

/// Configuration of a Dynamixel bus.
#[derive(Debug, Clone, PartialEq)]
pub struct DynamixelBusConfig {
    /// Joints in order (default: ids 1..=4, identity mapping).
    pub joints: Vec<JointMapping>,
    /// Tick conversion (default 4096 ticks/rev, tick 2048 = 0 rad, goals 0..=4095).
    pub ticks: TickScale,
    /// Timeouts, retries and silence detection.
    pub policy: RetryPolicy,
    /// The gripper servo, if one is on the bus.
    pub gripper: Option<GripperConfig>,
}

/// Gripper reads between two read-backs of its Torque Enable; also the
/// reads between two attempts (one request each, no retry) to bring up a
/// gripper that was up before and went down.
pub const GRIPPER_CHECK_EVERY: u64 = 10;
/// Reads between two attempts to bring up a gripper that has never
/// answered (absent, or its power off): rarely, so that a missing gripper
/// costs the joints' cycle one reply timeout a second at 100 Hz.
pub const GRIPPER_PROBE_EVERY: u64 = 100;

impl Default for DynamixelBusConfig {
    fn default() -> Self {
        Self {
            joints: default_joints(4),
            ticks: TickScale::default(),
            policy: RetryPolicy::default(),
            gripper: None,
        }
    }
}

/// A Dynamixel Protocol 2.0 bus client.
#[derive(Debug)]
pub struct DynamixelBus {
    link: SerialLink,
    cfg: DynamixelBusConfig,
    decoder: Decoder,
    stats: BusStats,
    last: Vec<JointReading>,
    live: Vec<bool>,
    tx: Vec<u8>,
    // Buffers of the cycle, kept from cycle to cycle so that a steady
    // cycle allocates nothing.
    params: Vec<u8>,
    body: Vec<u8>,
    waiting: Vec<u8>,
    replies: Vec<Reply>,
    reply_data: Vec<u8>,
    asked: Vec<bool>,
    answered: Vec<bool>,
    pending: Vec<usize>,
    out: Vec<JointReading>,
    /// The gripper is powered in mode 5 with its current limit.
    gripper_up: bool,
    /// Its goal, ticks, once the driver set one.
    gripper_goal: Option<i32>,
    gripper_reads: u64,
    gripper_ever_up: bool,
    gripper_last: GripperReading,
    /// Requests go out once, without retries (probing a gripper that is down).
    single_try: bool,
}

/// One error-free status packet of the last exchange; its parameters are
/// `reply_data[start..start + len]`.
#[derive(Debug, Clone, Copy)]
struct Reply {
    id: u8,
    error: u8,
    start: usize,
    len: usize,
}

impl DynamixelBus {
    /// Opens the serial port and creates the client.
    pub fn open(serial: &SerialConfig, cfg: DynamixelBusConfig) -> Result<Self> {
        Self::new(SerialLink::open(serial)?, cfg)
    }

    /// Creates the client on an open link (validates the configuration).
    pub fn new(link: SerialLink, cfg: DynamixelBusConfig) -> Result<Self> {
        validate_joints(&cfg.joints)?;
        cfg.policy.validate()?;
        if cfg.ticks.ticks_per_rev == 0 || cfg.ticks.min_tick > cfg.ticks.max_tick {
            return Err(Error::Config("bad tick scale".into()));
        }
        if let Some(g) = &cfg.gripper {
            g.validate()?;
            if g.servo_id == BROADCAST_ID || cfg.joints.iter().any(|j| j.servo_id == g.servo_id) {
                return Err(Error::Config(format!(
                    "gripper servo id {} is a joint's or the broadcast id",
                    g.servo_id
                )));
            }
        }
        Ok(Self {
            link,
            stats: BusStats::for_joints(&cfg.joints),
            last: vec![JointReading::default(); cfg.joints.len()],
            live: vec![false; cfg.joints.len()],
            decoder: Decoder::new(),
            tx: Vec::with_capacity(64),
            params: Vec::with_capacity(64),
            body: Vec::with_capacity(64),
            waiting: Vec::with_capacity(cfg.joints.len()),
            replies: Vec::with_capacity(cfg.joints.len()),
            reply_data: Vec::with_capacity(16 * cfg.joints.len()),
            asked: Vec::with_capacity(cfg.joints.len()),
            answered: Vec::with_capacity(cfg.joints.len()),
            pending: Vec::with_capacity(cfg.joints.len()),
            out: Vec::with_capacity(cfg.joints.len()),
            gripper_up: false,
            gripper_goal: None,
            gripper_reads: 0,
            gripper_ever_up: false,
            gripper_last: GripperReading::default(),
            single_try: false,
            cfg,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &DynamixelBusConfig {
        &self.cfg
    }

    /// Encodes an instruction from `self.params` into `self.tx`, for the
    /// servos in `self.waiting` to answer.
    fn encode(&mut self, id: u8, instruction: u8) -> Result<()> {
        self.tx.clear();
        encode_raw(id, instruction, &self.params, &mut self.tx)
    }

    /// Sends `self.tx` and collects into `self.replies` the error-free
    /// status packets of the ids in `self.waiting`, until all have answered
    /// (or failed) or the reply timeout passes.
    fn exchange(&mut self) -> Result<()> {
        self.link.discard_input()?;
        self.decoder.clear();
        self.link.write_all(&self.tx)?;
        self.replies.clear();
        self.reply_data.clear();
        if self.waiting.is_empty() {
            return Ok(());
        }
        let deadline = Instant::now() + self.cfg.policy.reply_timeout;
        let mut rx = [0u8; 512];
        loop {
            while let Some(r) = self.decoder.next_frame(&mut self.body) {
                match r {
                    Ok(id) if self.body[0] == code::STATUS => {
                        let Some(&error) = self.body.get(1) else {
                            self.stats.malformed += 1;
                            continue;
                        };
                        let Some(pos) = self.waiting.iter().position(|&w| w == id) else {
                            self.stats.stray += 1;
                            continue;
                        };
                        self.waiting.swap_remove(pos);
                        if let Some(i) = self.index_of(id) {
                            self.stats.servos[i].hardware_alert = error & status_error::ALERT != 0;
                        }
                        if error & status_error::CODE_MASK != 0 {
                            self.stats.status_errors += 1;
                        } else {
                            let start = self.reply_data.len();
                            self.reply_data.extend_from_slice(&self.body[2..]);
                            self.replies.push(Reply {
                                id,
                                error,
                                start,
                                len: self.body.len() - 2,
                            });
                        }
                    }
                    // Our own request echoed by a half-duplex adapter.
                    Ok(_) => {}
                    Err(Error::Crc { .. }) => self.stats.crc_errors += 1,
                    Err(_) => self.stats.malformed += 1,
                }
            }
            if self.waiting.is_empty() {
                break;
            }
            let n = self.link.read_until(&mut rx, deadline)?;
            if n == 0 {
                // Deadline: a false header may be holding back a real packet.
                if self.decoder.skip_stalled() {
                    continue;
                }
                break;
            }
            self.decoder.push(&rx[..n]);
        }
        self.stats.garbage_bytes = self.decoder.garbage_bytes();
        Ok(())
    }

    /// One request (`instruction` with `self.params`) to one servo, with
    /// retries; true when it answered without error (its status is
    /// `self.replies[0]`).
    fn ask(&mut self, id: u8, instruction: u8) -> Result<bool> {
        self.encode(id, instruction)?;
        let retries = if self.single_try {
            0
        } else {
            self.cfg.policy.retries
        };
        for attempt in 0..=retries {
            if attempt > 0 {
                self.stats.retries += 1;
            }
            self.waiting.clear();
            self.waiting.push(id);
            self.exchange()?;
            if !self.replies.is_empty() {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Reads `length` (1 to 4) bytes at `address` of one servo (with
    /// retries), as a little-endian value.
    fn read(&mut self, id: u8, address: u16, length: u16) -> Result<Option<u32>> {
        self.params.clear();
        self.params.extend_from_slice(&address.to_le_bytes());
        self.params.extend_from_slice(&length.to_le_bytes());
        if !self.ask(id, code::READ)? {
            return Ok(None);
        }
        let r = self.replies[0];
        if r.len != usize::from(length) || r.len > 4 {
            return Ok(None);
        }
        let mut v = [0u8; 4];
        v[..r.len].copy_from_slice(&self.reply_data[r.start..r.start + r.len]);
        Ok(Some(u32::from_le_bytes(v)))
    }

    /// Writes `data` at `address` of one servo; true when acknowledged.
    fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<bool> {
        self.params.clear();
        self.params.extend_from_slice(&address.to_le_bytes());
        self.params.extend_from_slice(data);
        self.ask(id, code::WRITE)
    }

    /// Brings the gripper up in mode 5 with its current limit (see the
    /// module's documentation); true when it is up.
    fn gripper_power_up(&mut self, g: &GripperConfig) -> Result<bool> {
        let id = g.servo_id;
        let Some(hw) = self.read(id, table::HARDWARE_ERROR_STATUS, 1)? else {
            return Ok(false);
        };
        if hw != 0 {
            // Shut down: only a reboot clears it.
            return Ok(false);
        }
        let Some(mode) = self.read(id, table::OPERATING_MODE, 1)? else {
            return Ok(false);
        };
        let Some(torque) = self.read(id, table::TORQUE_ENABLE, 1)? else {
            return Ok(false);
        };
        let mut powered = torque != 0;
        if mode != u32::from(table::MODE_CURRENT_BASED_POSITION) {
            // EEPROM: only with torque off.
            if powered && !self.write(id, table::TORQUE_ENABLE, &[0])? {
                return Ok(false);
            }
            powered = false;
            if !self.write(
                id,
                table::OPERATING_MODE,
                &[table::MODE_CURRENT_BASED_POSITION],
            )? {
                return Ok(false);
            }
        }
        if !self.write(id, table::GOAL_CURRENT, &g.goal_current_raw().to_le_bytes())? {
            return Ok(false);
        }
        if !powered {
            let Some(p) = self.read(id, table::PRESENT_POSITION, 4)? else {
                return Ok(false);
            };
            if !self.write(id, table::GOAL_POSITION, &(p as i32).to_le_bytes())? {
                return Ok(false);
            }
            if !self.write(id, table::TORQUE_ENABLE, &[1])? {
                return Ok(false);
            }
        }
        self.gripper_up = true;
        self.gripper_ever_up = true;
        Ok(true)
    }

    fn index_of(&self, id: u8) -> Option<usize> {
        self.cfg.joints.iter().position(|j| j.servo_id == id)
    }

    /// Starts a Sync Write of `length` bytes per servo at `address` in
    /// `self.params`; add each servo with [`Self::sync_entry`].
    fn sync_begin(&mut self, address: u16, length: u16) {
        self.params.clear();
        self.params.extend_from_slice(&address.to_le_bytes());
        self.params.extend_from_slice(&length.to_le_bytes());
    }

    fn sync_entry(&mut self, id: u8, data: &[u8]) {
        self.params.push(id);
        self.params.extend_from_slice(data);
    }

    /// Sends the Sync Write built in `self.params` (no answer), unless it
    /// has no servo.
    fn sync_send(&mut self) -> Result<()> {
        if self.params.len() <= 4 {
            return Ok(());
        }
        self.encode(BROADCAST_ID, code::SYNC_WRITE)?;
        self.waiting.clear();
        self.exchange()
    }
}

impl ServoBus for DynamixelBus {
    fn joint_count(&self) -> usize {
        self.cfg.joints.len()
    }

    fn goal_resolution_rad(&self, joint: usize) -> f64 {
        self.cfg
            .joints
            .get(joint)
            .map_or(0.0, |j| self.cfg.ticks.rad_per_tick() / j.scale)
    }

    fn start(&mut self) -> Result<()> {
        let mut any = false;
        for i in 0..self.cfg.joints.len() {
            let up = self.power_up(i)?.is_some();
            let s = &mut self.stats.servos[i];
            if up {
                any = true;
                s.silent = false;
                s.consecutive_misses = 0;
            } else {
                s.silent = true;
                s.consecutive_misses = self.cfg.policy.silent_after;
            }
        }
        self.gripper_up = false;
        if let Some(g) = self.cfg.gripper {
            // A gripper that does not answer now is brought up by a later
            // read; the joints do not wait for it.
            self.gripper_power_up(&g)?;
        }
        if any {
            Ok(())
        } else {
            Err(Error::NoServo(
                self.cfg
                    .joints
                    .iter()
                    .map(|j| u32::from(j.servo_id))
                    .collect(),
            ))
        }
    }

    fn power_up(&mut self, joint: usize) -> Result<Option<f64>> {
        let Some(j) = self.cfg.joints.get(joint).copied() else {
            return Err(Error::Count {
                expected: self.cfg.joints.len(),
                got: joint + 1,
            });
        };
        let id = j.servo_id;
        let Some(p) = self.read(id, table::PRESENT_POSITION, 4)? else {
            return Ok(None);
        };
        // The present position as it is, so the goal is exactly where it stands.
        let ticks = p as i32;
        if !self.write(id, table::GOAL_POSITION, &ticks.to_le_bytes())? {
            return Ok(None);
        }
        if !self.write(id, table::TORQUE_ENABLE, &[1])? {
            return Ok(None);
        }
        let q = j.servo_to_joint(self.cfg.ticks.ticks_to_rad(ticks));
        self.last[joint] = JointReading {
            position_rad: q,
            velocity_radps: 0.0,
            ok: true,
        };
        self.live[joint] = true;
        Ok(Some(q))
    }

    fn check_servo(&mut self, joint: usize) -> Result<ServoCheck> {
        let Some(id) = self.cfg.joints.get(joint).map(|j| j.servo_id) else {
            return Ok(ServoCheck::default());
        };
        let Some(torque) = self.read(id, table::TORQUE_ENABLE, 1)? else {
            return Ok(ServoCheck::default());
        };
        let Some(hw) = self.read(id, table::HARDWARE_ERROR_STATUS, 1)? else {
            return Ok(ServoCheck::default());
        };
        let hw = hw as u8;
        self.stats.servos[joint].hardware_error = hw;
        Ok(ServoCheck {
            answered: true,
            powered: torque != 0,
            hardware_error: hw,
        })
    }

    fn write_goals(&mut self, goals_rad: &[f64]) -> Result<()> {
        check_goals(goals_rad, self.cfg.joints.len())?;
        self.sync_begin(table::GOAL_POSITION, 4);
        for (i, &q) in goals_rad.iter().enumerate() {
            if self.live[i] {
                let j = self.cfg.joints[i];
                let t = self.cfg.ticks.rad_to_ticks(j.joint_to_servo(q));
                self.sync_entry(j.servo_id, &t.to_le_bytes());
            }
        }
        if let (Some(g), Some(t), true) = (self.cfg.gripper, self.gripper_goal, self.gripper_up) {
            self.sync_entry(g.servo_id, &t.to_le_bytes());
        }
        self.sync_send()
    }

    fn gripper(&self) -> Option<GripperConfig> {
        self.cfg.gripper
    }

    fn set_gripper_goal(&mut self, goal_rad: f64) -> Result<()> {
        if !goal_rad.is_finite() {
            return Err(Error::NonFinite("gripper goal"));
        }
        if self.cfg.gripper.is_some() {
            self.gripper_goal = Some(self.cfg.ticks.rad_to_ticks(goal_rad));
        }
        Ok(())
    }

    fn read_gripper(&mut self) -> Result<GripperReading> {
        let Some(g) = self.cfg.gripper else {
            return Ok(GripperReading::default());
        };
        self.gripper_reads += 1;
        let due = self.gripper_reads.is_multiple_of(GRIPPER_CHECK_EVERY);
        if !self.gripper_up {
            let every = if self.gripper_ever_up {
                GRIPPER_CHECK_EVERY
            } else {
                GRIPPER_PROBE_EVERY
            };
            let up = if self.gripper_reads.is_multiple_of(every) {
                self.single_try = true;
                let r = self.gripper_power_up(&g);
                self.single_try = false;
                r?
            } else {
                false
            };
            if !up {
                return Ok(GripperReading {
                    ok: false,
                    ..self.gripper_last
                });
            }
        } else if due {
            match self.read(g.servo_id, table::TORQUE_ENABLE, 1)? {
                Some(0) => {
                    // Rebooted (or shut down): up again at the next check.
                    self.gripper_up = false;
                    return Ok(GripperReading {
                        ok: false,
                        ..self.gripper_last
                    });
                }
                Some(_) => {}
                None => {
                    // Silent: probed again once every few cycles, so that
                    // its timeouts do not hold the joints' cycle up.
                    self.gripper_up = false;
                    return Ok(GripperReading {
                        ok: false,
                        ..self.gripper_last
                    });
                }
            }
        }
        self.params.clear();
        self.params
            .extend_from_slice(&table::GRIPPER_STATE_ADDRESS.to_le_bytes());
        self.params
            .extend_from_slice(&table::GRIPPER_STATE_LENGTH.to_le_bytes());
        let answered = self.ask(g.servo_id, code::READ)?;
        let parsed = if answered {
            let r = self.replies[0];
            let data = &self.reply_data[r.start..r.start + r.len];
            table::split_gripper_state(data)
                .filter(|_| r.len == usize::from(table::GRIPPER_STATE_LENGTH))
        } else {
            None
        };
        let Some((cur, vel, pos)) = parsed else {
            if answered {
                self.stats.malformed += 1;
            } else {
                self.gripper_up = false;
            }
            return Ok(GripperReading {
                ok: false,
                ..self.gripper_last
            });
        };
        let t = &self.cfg.ticks;
        self.gripper_last = GripperReading {
            position_rad: t.ticks_to_rad(pos),
            velocity_radps: t.raw_to_radps(vel),
            current_ma: f64::from(cur) * g.current_unit_ma,
            ok: true,
        };
        Ok(self.gripper_last)
    }

    fn read_states(&mut self) -> Result<&[JointReading]> {
        self.stats.cycles += 1;
        let policy = self.cfg.policy;
        let n = self.cfg.joints.len();
        due_joints_into(&self.stats, &policy, self.stats.cycles, &mut self.asked);
        self.answered.clear();
        self.answered.resize(n, false);
        self.pending.clear();
        self.pending.extend((0..n).filter(|&i| self.asked[i]));
        for attempt in 0..=policy.retries {
            if self.pending.is_empty() {
                break;
            }
            if attempt > 0 {
                self.stats.retries += 1;
            }
            self.params.clear();
            self.params
                .extend_from_slice(&table::STATE_ADDRESS.to_le_bytes());
            self.params
                .extend_from_slice(&table::STATE_LENGTH.to_le_bytes());
            self.waiting.clear();
            for &i in &self.pending {
                let id = self.cfg.joints[i].servo_id;
                self.params.push(id);
                self.waiting.push(id);
            }
            self.encode(BROADCAST_ID, code::SYNC_READ)?;
            self.exchange()?;
            for k in 0..self.replies.len() {
                let r = self.replies[k];
                let Some(i) = self.index_of(r.id) else {
                    continue;
                };
                let data = &self.reply_data[r.start..r.start + r.len];
                match table::split_state(data) {
                    Some((vel, pos)) if r.len == usize::from(table::STATE_LENGTH) => {
                        let j = self.cfg.joints[i];
                        let t = &self.cfg.ticks;
                        self.last[i] = JointReading {
                            position_rad: j.servo_to_joint(t.ticks_to_rad(pos)),
                            velocity_radps: j.servo_to_joint_rate(t.raw_to_radps(vel)),
                            ok: true,
                        };
                        self.stats.servos[i].hardware_alert = r.error & status_error::ALERT != 0;
                        self.answered[i] = true;
                    }
                    _ => self.stats.malformed += 1,
                }
            }
            // Silent servos being probed get one chance only.
            let (answered, servos) = (&self.answered, &self.stats.servos);
            self.pending.retain(|&i| !answered[i] && !servos[i].silent);
        }
        account_cycle(&mut self.stats, &policy, &self.asked, &self.answered);
        self.live.clone_from(&self.answered);
        self.out.clear();
        self.out.extend(
            self.last
                .iter()
                .zip(&self.answered)
                .map(|(r, &ok)| JointReading { ok, ..*r }),
        );
        Ok(&self.out)
    }

    fn stop(&mut self) -> Result<()> {
        self.sync_begin(table::TORQUE_ENABLE, 1);
        for i in 0..self.cfg.joints.len() {
            let id = self.cfg.joints[i].servo_id;
            self.sync_entry(id, &[0]);
        }
        if let Some(g) = self.cfg.gripper {
            self.sync_entry(g.servo_id, &[0]);
            self.gripper_up = false;
        }
        self.sync_send()
    }

    fn stats(&self) -> BusStats {
        self.stats.clone()
    }
}
