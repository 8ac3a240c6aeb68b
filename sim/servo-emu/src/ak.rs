//! Emulated CubeMars AK motors in MIT mode behind an emulated SLCAN
//! adapter on a pseudo-terminal.
//!
//! The adapter acknowledges `O`, `C`, `Sn` with `\r` and rejects with BEL
//! what a Lawicel adapter rejects (open twice, bitrate while open, frames
//! while closed, unknown lines); every accepted frame is acknowledged with
//! `z\r`/`Z\r` and delivered to the motors. A motor answers every special
//! frame, and commands while in motor mode, with a reply on the master id.
//! Commands with kp > 0 move the [`ServoModel`] towards p; kp = 0 leaves
//! the motor limp (no motion).

use std::time::Duration;

use uam_servo_bus::ak::{
    DEFAULT_MASTER_ID, MitRanges, MitReply, MitRequest, MitSpecial, decode_request,
};
use uam_servo_bus::can::CanFrame;
use uam_servo_bus::slcan::{Bitrate, Decoder, Message};
use uam_servo_bus::transport::CanTransport;

use crate::emulator::initial_state;
use crate::emulator::{EmuState, Protocol, ServoEmulator, ServoSet};
use crate::error::{Error, Result};
use crate::model::{Faults, ServoModel};
use crate::pty::{Clock, Runner, Ticker, lock};

/// Configuration of the emulated motors.
#[derive(Debug, Clone, PartialEq)]
pub struct AkEmuConfig {
    /// Motor CAN ids (default 1..=4).
    pub ids: Vec<u8>,
    /// Initial motor angles, rad (default all 0).
    pub initial_positions_rad: Vec<f64>,
    /// Field ranges (default AK80-9).
    pub ranges: MitRanges,
    /// Reply id (default 0).
    pub master_id: u16,
    /// Response time constant, s (default 0.05).
    pub tau_s: f64,
    /// Velocity cap, rad/s (default 5.0).
    pub max_velocity_radps: f64,
    /// How time advances.
    pub clock: Clock,
    /// When set, answers are delayed by the time the request and reply
    /// frames take on a CAN bus of this bitrate (standard data frame:
    /// 47 + 8·len bits before stuffing; stuffing taken as +20 %). The SLCAN
    /// serial link is taken as USB (no delay of its own).
    pub can_bitrate: Option<u32>,
}

impl Default for AkEmuConfig {
    fn default() -> Self {
        Self {
            ids: vec![1, 2, 3, 4],
            initial_positions_rad: Vec::new(),
            ranges: MitRanges::AK80_9,
            master_id: DEFAULT_MASTER_ID,
            tau_s: 0.05,
            max_velocity_radps: 5.0,
            clock: Clock::default(),
            can_bitrate: None,
        }
    }
}

/// What an AK motor holds beside its servo model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorState {
    /// In MIT motor mode (commands are executed).
    pub motor_mode: bool,
    /// Torque of the last command, N·m.
    pub torque_nm: f64,
}

/// The emulated SLCAN adapter and the motors' shared settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SlcanAdapter {
    ranges: MitRanges,
    master_id: u16,
    open: bool,
    bitrate: Option<Bitrate>,
}

/// The AK MIT-over-SLCAN part of an emulated bus: a Lawicel line decoder,
/// and the wire time of the frames on a CAN bus of `can_bitrate`.
#[derive(Debug)]
pub struct AkSlcan {
    decoder: Decoder,
    can_bitrate: Option<u32>,
    wire_bits: f64,
}

/// Emulated AK motors behind an SLCAN adapter on a pty (or on a CAN transport).
pub type EmulatedAkMotors = ServoEmulator<AkSlcan>;

type AkState = EmuState<AkSlcan>;

/// Bits of a standard CAN data frame on the wire, with 20 % bit stuffing.
fn can_frame_bits(len: usize) -> f64 {
    (47.0 + 8.0 * len as f64) * 1.2
}

impl Protocol for AkSlcan {
    type Config = AkEmuConfig;
    type Servo = MotorState;
    type Bus = SlcanAdapter;
    const NOISE_SEED: u64 = 0xD1B5_4A32_D192_ED03;

    fn servo_set(cfg: &AkEmuConfig) -> ServoSet<'_> {
        ServoSet {
            ids: &cfg.ids,
            initial_positions_rad: &cfg.initial_positions_rad,
            tau_s: cfg.tau_s,
            max_velocity_radps: cfg.max_velocity_radps,
            clock: cfg.clock,
        }
    }

    fn open(cfg: &AkEmuConfig) -> Result<(Self, SlcanAdapter)> {
        cfg.ranges
            .validate()
            .map_err(|e| Error::Config(e.to_string()))?;
        if cfg.ids.is_empty() || cfg.ids.iter().any(|&i| u16::from(i) == cfg.master_id) {
            return Err(Error::Config(
                "motor ids must be non-empty and differ from the master id".into(),
            ));
        }
        let proto = Self {
            decoder: Decoder::new(),
            can_bitrate: cfg.can_bitrate,
            wire_bits: 0.0,
        };
        let adapter = SlcanAdapter {
            ranges: cfg.ranges,
            master_id: cfg.master_id,
            open: false,
            bitrate: None,
        };
        Ok((proto, adapter))
    }

    fn servo(_: &AkEmuConfig, _: &SlcanAdapter, _: u8, _: &ServoModel) -> MotorState {
        MotorState::default()
    }

    fn on_input(&mut self, bytes: &[u8], st: &mut AkState, out: &mut Vec<u8>) {
        self.decoder.push(bytes);
        while let Some(m) = self.decoder.next_message() {
            let reply = match m {
                Ok(Message::Open) if !st.bus.open => {
                    st.bus.open = true;
                    Message::Ack
                }
                Ok(Message::Close) if st.bus.open => {
                    st.bus.open = false;
                    Message::Ack
                }
                Ok(Message::Bitrate(b)) if !st.bus.open => {
                    st.bus.bitrate = Some(b);
                    Message::Ack
                }
                Ok(Message::Frame(f)) if st.bus.open => {
                    st.counters.requests += 1;
                    Message::TxAck {
                        extended: f.is_extended(),
                    }
                    .encode_into(out);
                    self.wire_bits += can_frame_bits(f.len());
                    if deliver(st, &f, out) {
                        self.wire_bits += can_frame_bits(8);
                    }
                    continue;
                }
                // Replies from elsewhere are ignored.
                Ok(Message::Ack | Message::TxAck { .. } | Message::Error) => continue,
                Ok(_) => Message::Error,
                Err(_) => {
                    st.counters.bad_input += 1;
                    Message::Error
                }
            };
            reply.encode_into(out);
        }
    }

    fn take_wire_time(&mut self) -> Duration {
        let bits = std::mem::take(&mut self.wire_bits);
        match self.can_bitrate {
            Some(b) if b > 0 => Duration::from_secs_f64(bits / f64::from(b)),
            _ => Duration::ZERO,
        }
    }
}

/// Executes a frame and appends the answer; true when the motor answered.
fn deliver(st: &mut AkState, f: &CanFrame, out: &mut Vec<u8>) -> bool {
    match execute(st, f) {
        Some(id) => {
            answer(st, id, out);
            true
        }
        None => false,
    }
}

/// Executes a frame on the addressed motor; the id when it answers.
fn execute(st: &mut AkState, f: &CanFrame) -> Option<u8> {
    if f.is_extended() || f.is_remote() {
        return None;
    }
    let id = u8::try_from(f.id()).ok()?;
    let ranges = st.bus.ranges;
    let req = decode_request(f.data()).ok()?;
    if matches!(req, MitRequest::Command(_)) && st.servos.first().is_some_and(|s| s.id == id) {
        st.note_goal_write();
    }
    let m = st.servo(id)?;
    if m.faults.silent {
        return None;
    }
    match req {
        MitRequest::Special(MitSpecial::Enter) => m.proto.motor_mode = true,
        MitRequest::Special(MitSpecial::Exit) => {
            m.proto.motor_mode = false;
            m.model.enabled = false;
            m.proto.torque_nm = 0.0;
        }
        MitRequest::Special(MitSpecial::Zero) => {
            m.model.goal_rad -= m.model.position_rad;
            m.model.position_rad = 0.0;
        }
        MitRequest::Command(raw) => {
            if !m.proto.motor_mode {
                return None;
            }
            let c = raw.to_command(&ranges);
            m.model.goal_rad = c.p_rad;
            m.model.enabled = c.kp > 0.0;
            let t = c.kp * (c.p_rad - m.model.position_rad)
                + c.kd * (c.v_radps - m.model.velocity_radps)
                + c.t_nm;
            m.proto.torque_nm = t.clamp(ranges.t.min, ranges.t.max);
        }
    }
    Some(id)
}

/// The reply frame of motor `id`, with its fault schedule position.
fn reply_frame(st: &mut AkState, id: u8) -> Option<(CanFrame, Faults, u64)> {
    let (ranges, master) = (st.bus.ranges, st.bus.master_id);
    let m = st.servo(id)?;
    let (n, faults) = m.next_answer();
    let reply = MitReply {
        motor_id: id,
        position_rad: m.model.position_rad,
        velocity_radps: m.model.velocity_radps,
        current: m.proto.torque_nm,
    }
    .to_raw(&ranges);
    let frame = CanFrame::standard(master, &reply.pack()).ok()?;
    st.counters.replies += 1;
    Some((frame, faults, n))
}

fn answer(st: &mut AkState, id: u8, out: &mut Vec<u8>) {
    let Some((frame, f, n)) = reply_frame(st, id) else {
        return;
    };
    if Faults::hits(f.garbage_every, n) {
        for _ in 0..f.garbage_len {
            // Printable noise, never CR or BEL, closed by a CR: a bad line.
            out.push(b'!' + st.noise.next_byte() % 94);
        }
        out.push(b'\r');
        st.counters.garbage_bursts += 1;
    }
    let start = out.len();
    Message::Frame(frame).encode_into(out);
    if Faults::hits(f.corrupt_every, n) {
        // Replace the first data digit: the line no longer parses.
        if let Some(c) = out.get_mut(start + 5) {
            *c = b'X';
        }
        st.counters.corrupted += 1;
    }
}

/// What only AK motors and their adapter have.
impl ServoEmulator<AkSlcan> {
    /// Serves the motors directly on a CAN transport (e.g. a SocketCAN
    /// socket on `vcan0`) instead of a pty; `name` is what
    /// [`EmulatedAkMotors::device_path`] returns. Only the silent fault
    /// applies (CAN has no byte stream to corrupt).
    pub fn spawn_on_can<T: CanTransport + 'static>(
        mut transport: T,
        name: &str,
        cfg: AkEmuConfig,
    ) -> Result<Self> {
        let (_, mut state) = initial_state::<AkSlcan>(&cfg)?;
        state.bus.open = true;
        let mut ticker = Ticker::new(cfg.clock);
        let runner = Runner::spawn_loop(name.to_owned(), state, move |shared| {
            let Ok(rx) = transport.recv(Duration::from_millis(1)) else {
                return false;
            };
            let mut st = lock(shared);
            if let Some(dt) = ticker.elapsed_s() {
                st.advance(dt);
            }
            let Some(f) = rx else {
                return true;
            };
            st.counters.requests += 1;
            let reply = execute(&mut st, &f).and_then(|id| reply_frame(&mut st, id));
            drop(st);
            match reply {
                Some((frame, _, _)) => transport.send(&frame).is_ok(),
                None => true,
            }
        })?;
        Ok(Self::from_runner(runner, &cfg))
    }

    /// Whether each motor is in MIT motor mode, in id order.
    pub fn motor_mode(&self) -> Vec<bool> {
        self.state()
            .servos
            .iter()
            .map(|m| m.proto.motor_mode)
            .collect()
    }

    /// The adapter's state: channel open, bitrate set.
    pub fn adapter(&self) -> (bool, Option<Bitrate>) {
        let s = self.state();
        (s.bus.open, s.bus.bitrate)
    }

    /// Resets motor `id` (a power cycle): it leaves MIT mode and goes limp
    /// where it is, and ignores commands until it is told to enter MIT
    /// mode again.
    pub fn reset(&self, id: u8) {
        if let Some(m) = self.state().servo(id) {
            m.proto.motor_mode = false;
            m.model.enabled = false;
            m.model.goal_rad = m.model.position_rad;
            m.proto.torque_nm = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use uam_servo_bus::ak::MitCommand;

    fn device() -> (AkSlcan, AkState) {
        initial_state(&AkEmuConfig::default()).unwrap()
    }

    fn feed(dev: &mut AkSlcan, st: &mut AkState, bytes: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        dev.on_input(bytes, st, &mut out);
        out
    }

    #[test]
    fn lawicel_rules() {
        let (mut dev, mut st) = device();
        let enter =
            Message::Frame(CanFrame::standard(1, &MitSpecial::Enter.encode()).unwrap()).encode();
        assert_eq!(
            feed(&mut dev, &mut st, &enter),
            b"\x07",
            "frame while closed"
        );
        assert_eq!(
            feed(&mut dev, &mut st, b"C\r"),
            b"\x07",
            "close while closed"
        );
        assert_eq!(feed(&mut dev, &mut st, b"S6\rO\r"), b"\r\r");
        assert_eq!(
            feed(&mut dev, &mut st, b"S8\r"),
            b"\x07",
            "bitrate while open"
        );
        assert_eq!(feed(&mut dev, &mut st, b"O\r"), b"\x07", "open twice");
        assert_eq!(feed(&mut dev, &mut st, b"what\r"), b"\x07");
        let out = feed(&mut dev, &mut st, &enter);
        assert!(
            out.starts_with(b"z\rt0006"),
            "{:?}",
            String::from_utf8_lossy(&out)
        );
        assert_eq!(st.bus.bitrate, Some(Bitrate::K500));
        assert!(st.servos[0].proto.motor_mode);
    }

    #[test]
    fn commands_are_ignored_outside_motor_mode() {
        let (mut dev, mut st) = device();
        feed(&mut dev, &mut st, b"O\r");
        let cmd = MitCommand {
            p_rad: 1.0,
            v_radps: 0.0,
            kp: 10.0,
            kd: 1.0,
            t_nm: 0.0,
        }
        .encode(&st.bus.ranges)
        .unwrap();
        let f = Message::Frame(CanFrame::standard(2, &cmd).unwrap()).encode();
        assert_eq!(feed(&mut dev, &mut st, &f), b"z\r");
        assert_eq!(st.servos[1].model.goal_rad, 0.0);
    }

    proptest! {
        #[test]
        fn any_input_is_survived(chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..64), 0..6),
                                 id in 0u16..8, data in prop::collection::vec(any::<u8>(), 0..9)) {
            let (mut dev, mut st) = device();
            feed(&mut dev, &mut st, b"O\r");
            for c in &chunks {
                feed(&mut dev, &mut st, c);
            }
            let f = Message::Frame(CanFrame::standard(id, &data).unwrap()).encode();
            feed(&mut dev, &mut st, &f);
            st.advance(0.01);
            prop_assert!(st.servos.iter().all(|m| m.model.position_rad.is_finite()));
        }
    }
}
