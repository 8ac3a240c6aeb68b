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
    BusStats, JointMapping, JointReading, RetryPolicy, ServoBus, ServoCheck, account_cycle,
    check_goals, default_joints, due_joints, validate_joints,
};
use crate::dynamixel::packet::status_error;
use crate::dynamixel::table::{self, TickScale};
use crate::dynamixel::{BROADCAST_ID, Decoder, Instruction, Packet, Status, SyncWriteEntry};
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
}

impl Default for DynamixelBusConfig {
    fn default() -> Self {
        Self {
            joints: default_joints(4),
            ticks: TickScale::default(),
            policy: RetryPolicy::default(),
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
        Ok(Self {
            link,
            stats: BusStats::for_joints(&cfg.joints),
            last: vec![JointReading::default(); cfg.joints.len()],
            live: vec![false; cfg.joints.len()],
            cfg,
            decoder: Decoder::new(),
            tx: Vec::with_capacity(64),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &DynamixelBusConfig {
        &self.cfg
    }

    /// Sends `packet` and collects the error-free status packets of the
    /// `expect` ids, until all have answered (or failed) or the reply
    /// timeout passes.
    fn transact(&mut self, packet: &Packet, expect: &[u8]) -> Result<Vec<Status>> {
        self.tx.clear();
        packet.encode_into(&mut self.tx)?;
        self.link.discard_input()?;
        self.decoder.clear();
        self.link.write_all(&self.tx)?;
        let mut got = Vec::with_capacity(expect.len());
        if expect.is_empty() {
            return Ok(got);
        }
        let mut waiting = expect.to_vec();
        let deadline = Instant::now() + self.cfg.policy.reply_timeout;
        let mut rx = [0u8; 512];
        loop {
            while let Some(r) = self.decoder.next_packet() {
                match r {
                    Ok(Packet::Status(st)) => match waiting.iter().position(|&id| id == st.id) {
                        Some(pos) => {
                            waiting.swap_remove(pos);
                            if let Some(i) = self.index_of(st.id) {
                                self.stats.servos[i].hardware_alert =
                                    st.error & status_error::ALERT != 0;
                            }
                            if st.has_instruction_error() {
                                self.stats.status_errors += 1;
                            } else {
                                got.push(st);
                            }
                        }
                        None => self.stats.stray += 1,
                    },
                    // Our own request echoed by a half-duplex adapter.
                    Ok(Packet::Instruction { .. }) => {}
                    Err(Error::Crc { .. }) => self.stats.crc_errors += 1,
                    Err(_) => self.stats.malformed += 1,
                }
            }
            if waiting.is_empty() {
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
        Ok(got)
    }

    /// One request to one servo with retries; the error-free status if any.
    fn ask(&mut self, id: u8, instruction: Instruction) -> Result<Option<Status>> {
        let packet = Packet::Instruction { id, instruction };
        for attempt in 0..=self.cfg.policy.retries {
            if attempt > 0 {
                self.stats.retries += 1;
            }
            if let Some(st) = self.transact(&packet, &[id])?.pop() {
                return Ok(Some(st));
            }
        }
        Ok(None)
    }

    /// Reads `length` bytes at `address` of one servo (with retries).
    fn read(&mut self, id: u8, address: u16, length: u16) -> Result<Option<Vec<u8>>> {
        let st = self.ask(id, Instruction::Read { address, length })?;
        Ok(st
            .map(|s| s.params)
            .filter(|p| p.len() == usize::from(length)))
    }

    /// Writes `data` at `address` of one servo; true when acknowledged.
    fn write(&mut self, id: u8, address: u16, data: Vec<u8>) -> Result<bool> {
        Ok(self
            .ask(id, Instruction::Write { address, data })?
            .is_some())
    }

    fn index_of(&self, id: u8) -> Option<usize> {
        self.cfg.joints.iter().position(|j| j.servo_id == id)
    }

    fn sync_write(
        &mut self,
        address: u16,
        entries: Vec<SyncWriteEntry>,
        length: u16,
    ) -> Result<()> {
        let p = Packet::Instruction {
            id: BROADCAST_ID,
            instruction: Instruction::SyncWrite {
                address,
                length,
                entries,
            },
        };
        self.transact(&p, &[]).map(|_| ())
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
        let ticks = i32::from_le_bytes([p[0], p[1], p[2], p[3]]);
        if !self.write(id, table::GOAL_POSITION, ticks.to_le_bytes().to_vec())? {
            return Ok(None);
        }
        if !self.write(id, table::TORQUE_ENABLE, vec![1])? {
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
        self.stats.servos[joint].hardware_error = hw[0];
        Ok(ServoCheck {
            answered: true,
            powered: torque[0] != 0,
            hardware_error: hw[0],
        })
    }

    fn write_goals(&mut self, goals_rad: &[f64]) -> Result<()> {
        check_goals(goals_rad, self.cfg.joints.len())?;
        let entries: Vec<SyncWriteEntry> = self
            .cfg
            .joints
            .iter()
            .zip(goals_rad)
            .zip(&self.live)
            .filter(|(_, live)| **live)
            .map(|((j, &q), _)| SyncWriteEntry {
                id: j.servo_id,
                data: self
                    .cfg
                    .ticks
                    .rad_to_ticks(j.joint_to_servo(q))
                    .to_le_bytes()
                    .to_vec(),
            })
            .collect();
        if entries.is_empty() {
            return Ok(());
        }
        self.sync_write(table::GOAL_POSITION, entries, 4)
    }

    fn read_states(&mut self) -> Result<Vec<JointReading>> {
        self.stats.cycles += 1;
        let policy = self.cfg.policy;
        let asked = due_joints(&self.stats, &policy, self.stats.cycles);
        let mut answered = vec![false; asked.len()];
        let mut pending: Vec<usize> = (0..asked.len()).filter(|&i| asked[i]).collect();
        for attempt in 0..=policy.retries {
            if pending.is_empty() {
                break;
            }
            if attempt > 0 {
                self.stats.retries += 1;
            }
            let ids: Vec<u8> = pending
                .iter()
                .map(|&i| self.cfg.joints[i].servo_id)
                .collect();
            let request = Packet::Instruction {
                id: BROADCAST_ID,
                instruction: Instruction::SyncRead {
                    address: table::STATE_ADDRESS,
                    length: table::STATE_LENGTH,
                    ids: ids.clone(),
                },
            };
            for st in self.transact(&request, &ids)? {
                let Some(i) = self.index_of(st.id) else {
                    continue;
                };
                match table::split_state(&st.params) {
                    Some((vel, pos)) if st.params.len() == usize::from(table::STATE_LENGTH) => {
                        let j = self.cfg.joints[i];
                        let t = &self.cfg.ticks;
                        self.last[i] = JointReading {
                            position_rad: j.servo_to_joint(t.ticks_to_rad(pos)),
                            velocity_radps: j.servo_to_joint_rate(t.raw_to_radps(vel)),
                            ok: true,
                        };
                        self.stats.servos[i].hardware_alert = st.error & status_error::ALERT != 0;
                        answered[i] = true;
                    }
                    _ => self.stats.malformed += 1,
                }
            }
            // Silent servos being probed get one chance only.
            pending.retain(|&i| !answered[i] && !self.stats.servos[i].silent);
        }
        account_cycle(&mut self.stats, &policy, &asked, &answered);
        self.live.clone_from(&answered);
        Ok(self
            .last
            .iter()
            .zip(&answered)
            .map(|(r, &ok)| JointReading { ok, ..*r })
            .collect())
    }

    fn stop(&mut self) -> Result<()> {
        let entries = self
            .cfg
            .joints
            .iter()
            .map(|j| SyncWriteEntry {
                id: j.servo_id,
                data: vec![0],
            })
            .collect();
        self.sync_write(table::TORQUE_ENABLE, entries, 1)
    }

    fn stats(&self) -> BusStats {
        self.stats.clone()
    }
}
