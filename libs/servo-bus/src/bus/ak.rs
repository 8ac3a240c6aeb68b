//! CubeMars AK-series motors in MIT mode on any [`CanTransport`].
//!
//! Position mode: each cycle sends one MIT command per motor (p = goal,
//! v = 0 or a feed-forward rate, the configured kp and kd, t = 0) and
//! collects the replies on the master id. A motor's reply to its command is
//! its measurement, so [`ServoBus::read_states`] returns the replies of the
//! last [`ServoBus::write_goals`]; called twice without a write in between it
//! sends the last goals again (or, before any goal, a zero-gain command,
//! which moves nothing).
//!
//! MIT mode has no read-back of the mode. A motor that goes silent may have
//! reset (a reset motor is out of MIT mode), so once it is flagged silent it
//! is probed with the enter-MIT-mode frame, which it answers in any mode
//! and which does not move it (no gains until the next command). A motor
//! that answers such a probe gets no goal until [`ServoBus::power_up`] has
//! taken its present position: [`ServoBus::check_servo`] reports it as not
//! powered until then.

use std::time::Instant;

use super::{
    BusStats, JointMapping, JointReading, RetryPolicy, ServoBus, ServoCheck, account_cycle,
    check_goals, default_joints, due_joints, validate_joints,
};
use crate::ak::{DEFAULT_MASTER_ID, MitCommand, MitRanges, MitReplyRaw, MitSpecial};
use crate::can::CanFrame;
use crate::error::{Error, Result};
use crate::transport::CanTransport;

/// Configuration of an AK bus.
#[derive(Debug, Clone, PartialEq)]
pub struct AkBusConfig {
    /// Joints in order; `servo_id` is the motor's CAN id (default 1..=4).
    pub joints: Vec<JointMapping>,
    /// The motor model's field ranges (default AK80-9).
    pub ranges: MitRanges,
    /// Position gain sent with every goal (default 20).
    pub kp: f64,
    /// Velocity gain sent with every goal (default 1).
    pub kd: f64,
    /// CAN id the motors reply on (default 0).
    pub master_id: u16,
    /// Timeouts, retries and silence detection.
    pub policy: RetryPolicy,
}

impl Default for AkBusConfig {
    fn default() -> Self {
        Self {
            joints: default_joints(4),
            ranges: MitRanges::AK80_9,
            kp: 20.0,
            kd: 1.0,
            master_id: DEFAULT_MASTER_ID,
            policy: RetryPolicy::default(),
        }
    }
}

/// An AK MIT-mode bus client.
#[derive(Debug)]
pub struct AkBus<T: CanTransport> {
    transport: T,
    cfg: AkBusConfig,
    stats: BusStats,
    last: Vec<JointReading>,
    out: Vec<JointReading>,
    fresh: Option<Vec<bool>>,
    last_goals: Option<Vec<f64>>,
    /// Per motor: in MIT mode with a goal taken from its position.
    entered: Vec<bool>,
    /// Per motor: answered the last exchange it was asked in.
    answered_last: Vec<bool>,
}

impl<T: CanTransport> AkBus<T> {
    /// Creates the client (validates the configuration).
    pub fn new(transport: T, cfg: AkBusConfig) -> Result<Self> {
        validate_joints(&cfg.joints)?;
        cfg.policy.validate()?;
        cfg.ranges.validate()?;
        if !(cfg.kp.is_finite() && cfg.kd.is_finite()) || cfg.master_id > 0x7FF {
            return Err(Error::Config(
                "kp/kd must be finite, master id 11-bit".into(),
            ));
        }
        if cfg
            .joints
            .iter()
            .any(|j| u16::from(j.servo_id) == cfg.master_id)
        {
            return Err(Error::Config("a motor id equals the master id".into()));
        }
        let n = cfg.joints.len();
        Ok(Self {
            transport,
            stats: BusStats::for_joints(&cfg.joints),
            last: vec![JointReading::default(); cfg.joints.len()],
            out: Vec::with_capacity(cfg.joints.len()),
            cfg,
            fresh: None,
            last_goals: None,
            entered: vec![false; n],
            answered_last: vec![false; n],
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &AkBusConfig {
        &self.cfg
    }

    /// The transport.
    pub fn transport(&self) -> &T {
        &self.transport
    }

    /// Sends goals with feed-forward joint rates (rad/s); otherwise as
    /// [`ServoBus::write_goals`].
    pub fn write_commands(&mut self, goals_rad: &[f64], rates_radps: &[f64]) -> Result<()> {
        let n = self.cfg.joints.len();
        check_goals(goals_rad, n)?;
        check_goals(rates_radps, n)?;
        let mut frames = Vec::with_capacity(n);
        for (i, ((j, &q), &qd)) in self
            .cfg
            .joints
            .iter()
            .zip(goals_rad)
            .zip(rates_radps)
            .enumerate()
        {
            if !self.entered[i] {
                frames.push(self.hold_frame(i)?);
                continue;
            }
            let cmd = MitCommand {
                p_rad: j.joint_to_servo(q),
                v_radps: j.joint_to_servo_rate(qd),
                kp: self.cfg.kp,
                kd: self.cfg.kd,
                t_nm: 0.0,
            };
            frames.push(CanFrame::standard(
                u16::from(j.servo_id),
                &cmd.encode(&self.cfg.ranges)?,
            )?);
        }
        self.last_goals = Some(goals_rad.to_vec());
        self.cycle(&frames)
    }

    /// One exchange: send each due motor its frame, collect replies, retry
    /// the missing ones, account the cycle.
    fn cycle(&mut self, frames: &[CanFrame]) -> Result<()> {
        self.stats.cycles += 1;
        let policy = self.cfg.policy;
        let asked = due_joints(&self.stats, &policy, self.stats.cycles);
        let answered = self.exchange(frames, &asked)?;
        account_cycle(&mut self.stats, &policy, &asked, &answered);
        for (i, s) in self.stats.servos.iter().enumerate() {
            if s.silent {
                // It may have reset: out of MIT mode, position unknown.
                self.entered[i] = false;
            }
            if asked[i] {
                self.answered_last[i] = answered[i];
            }
        }
        self.fresh = Some(answered);
        Ok(())
    }

    /// The frame for a motor that must not get a goal: enter MIT mode
    /// (answered in any mode, moves nothing) once it is flagged silent,
    /// else a zero-gain command.
    fn hold_frame(&self, i: usize) -> Result<CanFrame> {
        let id = u16::from(self.cfg.joints[i].servo_id);
        if self.stats.servos[i].silent {
            return CanFrame::standard(id, &MitSpecial::Enter.encode());
        }
        CanFrame::standard(id, &MitCommand::IDLE.encode(&self.cfg.ranges)?)
    }

    fn exchange(&mut self, frames: &[CanFrame], asked: &[bool]) -> Result<Vec<bool>> {
        let mut answered = vec![false; asked.len()];
        let mut pending: Vec<usize> = (0..asked.len()).filter(|&i| asked[i]).collect();
        for attempt in 0..=self.cfg.policy.retries {
            if pending.is_empty() {
                break;
            }
            if attempt > 0 {
                self.stats.retries += 1;
            }
            self.transport.discard_input()?;
            for &i in &pending {
                self.transport.send(&frames[i])?;
            }
            let deadline = Instant::now() + self.cfg.policy.reply_timeout;
            while pending.iter().any(|&i| !answered[i]) {
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    break;
                }
                let Some(f) = self.transport.recv(left)? else {
                    break;
                };
                if let Some(i) = self.accept(&f) {
                    answered[i] = true;
                }
            }
            pending.retain(|&i| !answered[i] && !self.stats.servos[i].silent);
        }
        Ok(answered)
    }

    /// Parses a reply; the joint index when it is one of ours.
    fn accept(&mut self, f: &CanFrame) -> Option<usize> {
        if f.is_extended() || f.is_remote() || f.id() != u32::from(self.cfg.master_id) {
            self.stats.stray += 1;
            return None;
        }
        let Ok(raw) = MitReplyRaw::unpack(f.data()) else {
            self.stats.malformed += 1;
            return None;
        };
        let Some(i) = self
            .cfg
            .joints
            .iter()
            .position(|j| j.servo_id == raw.motor_id)
        else {
            self.stats.stray += 1;
            return None;
        };
        let r = raw.to_reply(&self.cfg.ranges);
        let j = self.cfg.joints[i];
        self.last[i] = JointReading {
            position_rad: j.servo_to_joint(r.position_rad),
            velocity_radps: j.servo_to_joint_rate(r.velocity_radps),
            ok: true,
        };
        self.stats.servos[i].hardware_alert = raw.error.is_some_and(|e| e != 0);
        Some(i)
    }

    fn special_frames(&self, s: MitSpecial) -> Result<Vec<CanFrame>> {
        self.cfg
            .joints
            .iter()
            .map(|j| CanFrame::standard(u16::from(j.servo_id), &s.encode()))
            .collect()
    }
}

impl<T: CanTransport> ServoBus for AkBus<T> {
    fn joint_count(&self) -> usize {
        self.cfg.joints.len()
    }

    fn goal_resolution_rad(&self, joint: usize) -> f64 {
        // The MIT command's position field: 16 bits over the model's range.
        let p = self.cfg.ranges.p;
        self.cfg
            .joints
            .get(joint)
            .map_or(0.0, |j| (p.max - p.min) / 65535.0 / j.scale)
    }

    fn start(&mut self) -> Result<()> {
        let frames = self.special_frames(MitSpecial::Enter)?;
        let all = vec![true; frames.len()];
        let answered = self.exchange(&frames, &all)?;
        for (s, &ok) in self.stats.servos.iter_mut().zip(&answered) {
            s.silent = !ok;
            s.consecutive_misses = if ok { 0 } else { self.cfg.policy.silent_after };
        }
        self.fresh = Some(answered.clone());
        self.entered.clone_from(&answered);
        self.answered_last.clone_from(&answered);
        if answered.iter().any(|&a| a) {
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

    fn write_goals(&mut self, goals_rad: &[f64]) -> Result<()> {
        let zeros = vec![0.0; self.cfg.joints.len()];
        self.write_commands(goals_rad, &zeros)
    }

    fn read_states(&mut self) -> Result<&[JointReading]> {
        if self.fresh.is_none() {
            match self.last_goals.clone() {
                Some(goals) => self.write_goals(&goals)?,
                None => {
                    // Zero gains and zero torque: a measurement that moves nothing.
                    let mut frames = Vec::with_capacity(self.cfg.joints.len());
                    for j in &self.cfg.joints {
                        let data = MitCommand::IDLE.encode(&self.cfg.ranges)?;
                        frames.push(CanFrame::standard(u16::from(j.servo_id), &data)?);
                    }
                    self.cycle(&frames)?;
                }
            }
        }
        let answered = self.fresh.take().unwrap_or_default();
        self.out.clear();
        self.out
            .extend(self.last.iter().enumerate().map(|(i, r)| JointReading {
                ok: answered.get(i).copied().unwrap_or(false),
                ..*r
            }));
        Ok(&self.out)
    }

    fn stop(&mut self) -> Result<()> {
        for f in self.special_frames(MitSpecial::Exit)? {
            self.transport.send(&f)?;
        }
        Ok(())
    }

    fn check_servo(&mut self, joint: usize) -> Result<ServoCheck> {
        let answered = self.answered_last.get(joint).copied().unwrap_or(false);
        Ok(ServoCheck {
            answered,
            powered: answered && self.entered.get(joint).copied().unwrap_or(false),
            hardware_error: 0,
        })
    }

    fn power_up(&mut self, joint: usize) -> Result<Option<f64>> {
        if joint >= self.cfg.joints.len() {
            return Err(Error::Count {
                expected: self.cfg.joints.len(),
                got: joint + 1,
            });
        }
        let frames = self.special_frames(MitSpecial::Enter)?;
        let mut only = vec![false; frames.len()];
        only[joint] = true;
        let answered = self.exchange(&frames, &only)?;
        self.answered_last[joint] = answered[joint];
        self.entered[joint] = answered[joint];
        Ok(answered[joint].then(|| self.last[joint].position_rad))
    }

    fn stats(&self) -> BusStats {
        let mut s = self.stats.clone();
        let c = self.transport.counters();
        s.malformed += c.malformed;
        s.adapter_errors += c.adapter_errors;
        s
    }
}
