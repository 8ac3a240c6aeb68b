//! One emulated servo bus over any protocol: the servo models, faults and
//! counters every bus has, served from a background thread; a
//! [`Protocol`] says how request bytes are parsed and answered.
//!
//! [`ServoEmulator<Dynamixel>`](crate::EmulatedDynamixelBus) and
//! [`ServoEmulator<AkSlcan>`](crate::EmulatedAkMotors) are the two buses;
//! what only one of them has (a reboot, an adapter) is in its module.

use std::fmt;
use std::sync::MutexGuard;
use std::time::Duration;

use crate::error::Result;
use crate::model::{EmuCounters, Faults, Noise, ServoModel};
use crate::pty::{Clock, Pty, Runner, Ticker, lock};

/// What every emulated bus is made of, whatever its protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoSet<'a> {
    /// Servo ids, in configuration order.
    pub ids: &'a [u8],
    /// Initial servo angles, rad (shorter lists pad with 0).
    pub initial_positions_rad: &'a [f64],
    /// Response time constant, s.
    pub tau_s: f64,
    /// Velocity cap, rad/s.
    pub max_velocity_radps: f64,
    /// How time advances.
    pub clock: Clock,
}

/// The protocol part of an emulated bus: what a Dynamixel bus on a serial
/// pty and AK motors behind an SLCAN adapter do differently. Implemented by
/// [`Dynamixel`](crate::Dynamixel) and [`AkSlcan`](crate::AkSlcan).
pub trait Protocol: Sized + Send + 'static {
    /// Settings of a bus of this protocol.
    type Config;
    /// What each servo holds beside its [`ServoModel`] (a control table, a motor mode).
    type Servo: Send + fmt::Debug + 'static;
    /// What the bus holds beside its servos (a tick scale, an adapter's state).
    type Bus: Send + fmt::Debug + 'static;
    /// Seed of the generator of garbage bytes.
    const NOISE_SEED: u64;

    /// The servos of `cfg`.
    fn servo_set(cfg: &Self::Config) -> ServoSet<'_>;
    /// Checks `cfg`; the protocol part (stream decoder, wire timing) and the bus state.
    fn open(cfg: &Self::Config) -> Result<(Self, Self::Bus)>;
    /// The protocol state of servo `id` at start, `model` at rest at its initial angle.
    fn servo(cfg: &Self::Config, bus: &Self::Bus, id: u8, model: &ServoModel) -> Self::Servo;
    /// Parses received bytes, executes every complete request on `state`
    /// and appends the answers to `out`.
    fn on_input(&mut self, bytes: &[u8], state: &mut EmuState<Self>, out: &mut Vec<u8>);
    /// Time the bytes handled since the last call would have spent on the
    /// emulated wire; the emulator waits that long before answering.
    fn take_wire_time(&mut self) -> Duration {
        Duration::ZERO
    }
}

/// One emulated servo: its model, its faults and its protocol state.
#[derive(Debug)]
pub(crate) struct EmuServo<S> {
    pub(crate) id: u8,
    pub(crate) model: ServoModel,
    pub(crate) faults: Faults,
    answers: u64,
    pub(crate) proto: S,
}

impl<S> EmuServo<S> {
    /// Counts an answer; its number and the faults that apply to it.
    pub(crate) fn next_answer(&mut self) -> (u64, Faults) {
        self.answers += 1;
        (self.answers, self.faults)
    }
}

/// The state an emulator's thread and its owner share: servos, the bus's
/// protocol state, counters.
pub struct EmuState<P: Protocol> {
    pub(crate) servos: Vec<EmuServo<P::Servo>>,
    pub(crate) bus: P::Bus,
    pub(crate) counters: EmuCounters,
    pub(crate) noise: Noise,
    goal_writes: Vec<std::time::Instant>,
}

impl<P: Protocol> fmt::Debug for EmuState<P> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("EmuState")
            .field("servos", &self.servos)
            .field("bus", &self.bus)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl<P: Protocol> EmuState<P> {
    /// The servos of `cfg` at rest, torque off, no faults.
    pub(crate) fn new(cfg: &P::Config, bus: P::Bus) -> Self {
        let set = P::servo_set(cfg);
        let servos = set
            .ids
            .iter()
            .enumerate()
            .map(|(k, &id)| {
                let q0 = set.initial_positions_rad.get(k).copied().unwrap_or(0.0);
                let model = ServoModel::new(q0, set.tau_s, set.max_velocity_radps);
                EmuServo {
                    id,
                    proto: P::servo(cfg, &bus, id, &model),
                    model,
                    faults: Faults::none(),
                    answers: 0,
                }
            })
            .collect();
        Self {
            servos,
            bus,
            counters: EmuCounters::default(),
            noise: Noise::new(P::NOISE_SEED),
            goal_writes: Vec::new(),
        }
    }

    /// Notes that the goals were written now (the most recent
    /// [`MAX_GOAL_WRITES`] are kept).
    pub(crate) fn note_goal_write(&mut self) {
        if self.goal_writes.len() >= MAX_GOAL_WRITES {
            self.goal_writes.drain(..MAX_GOAL_WRITES / 2);
        }
        self.goal_writes.push(std::time::Instant::now());
    }

    /// Servo `id`, if the bus has it.
    pub(crate) fn servo(&mut self, id: u8) -> Option<&mut EmuServo<P::Servo>> {
        self.servos.iter_mut().find(|s| s.id == id)
    }

    /// Advances every servo model by `dt` seconds.
    pub(crate) fn advance(&mut self, dt: f64) {
        for s in &mut self.servos {
            s.model.step(dt);
        }
    }

    fn each<T>(&self, f: impl Fn(&EmuServo<P::Servo>) -> T) -> Vec<T> {
        self.servos.iter().map(f).collect()
    }
}

/// How many goal-write times an emulator keeps.
pub const MAX_GOAL_WRITES: usize = 100_000;

/// The protocol part and the initial state of a bus of `cfg`.
pub(crate) fn initial_state<P: Protocol>(cfg: &P::Config) -> Result<(P, EmuState<P>)> {
    let (proto, bus) = P::open(cfg)?;
    Ok((proto, EmuState::new(cfg, bus)))
}

/// A running emulated servo bus. Dropping it stops the thread.
pub struct ServoEmulator<P: Protocol> {
    runner: Runner<EmuState<P>>,
    ids: Vec<u8>,
}

impl<P: Protocol> fmt::Debug for ServoEmulator<P> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ServoEmulator")
            .field("device", &self.runner.path)
            .field("ids", &self.ids)
            .finish_non_exhaustive()
    }
}

impl<P: Protocol> ServoEmulator<P> {
    /// Opens a pty and starts serving it on a background thread.
    pub fn spawn(cfg: P::Config) -> Result<Self> {
        let (mut proto, state) = initial_state::<P>(&cfg)?;
        let pty = Pty::open()?;
        let path = pty.path().to_owned();
        let mut buf = [0u8; 1024];
        let mut out = Vec::with_capacity(256);
        let mut ticker = Ticker::new(P::servo_set(&cfg).clock);
        let runner = Runner::spawn_loop(path, state, move |shared| {
            let Ok(n) = pty.read(&mut buf, 1) else {
                return false;
            };
            let mut state = lock(shared);
            if let Some(dt) = ticker.elapsed_s() {
                state.advance(dt);
            }
            if n == 0 {
                return true;
            }
            out.clear();
            proto.on_input(&buf[..n], &mut state, &mut out);
            drop(state);
            let wire = proto.take_wire_time();
            if !wire.is_zero() {
                std::thread::sleep(wire);
            }
            pty.write(&out).is_ok()
        })?;
        Ok(Self::from_runner(runner, &cfg))
    }

    /// An emulator around a thread that already runs.
    pub(crate) fn from_runner(runner: Runner<EmuState<P>>, cfg: &P::Config) -> Self {
        Self {
            runner,
            ids: P::servo_set(cfg).ids.to_vec(),
        }
    }

    /// The shared state, locked.
    pub(crate) fn state(&self) -> MutexGuard<'_, EmuState<P>> {
        self.runner.state()
    }

    /// The device to open: the pty slave path (or the name given to a CAN emulator).
    pub fn device_path(&self) -> &str {
        &self.runner.path
    }

    /// Servo ids in configuration order.
    pub fn ids(&self) -> &[u8] {
        &self.ids
    }

    /// True servo angles, rad, in id order.
    pub fn positions(&self) -> Vec<f64> {
        self.state().each(|s| s.model.position_rad)
    }

    /// Servo rates, rad/s, in id order.
    pub fn velocities(&self) -> Vec<f64> {
        self.state().each(|s| s.model.velocity_radps)
    }

    /// Current goals, rad, in id order.
    pub fn goals(&self) -> Vec<f64> {
        self.state().each(|s| s.model.goal_rad)
    }

    /// Whether each servo drives towards its goal (Dynamixel torque on, AK
    /// kp > 0), in id order.
    pub fn torque_enabled(&self) -> Vec<bool> {
        self.state().each(|s| s.model.enabled)
    }

    /// Moves servo `id` to `rad` (goal too), e.g. to set an initial pose.
    pub fn set_position(&self, id: u8, rad: f64) {
        if let Some(s) = self.state().servo(id) {
            s.model.position_rad = rad;
            s.model.goal_rad = rad;
            s.model.velocity_radps = 0.0;
        }
    }

    /// Sets the faults of servo `id` (replacing earlier ones).
    pub fn set_fault(&self, id: u8, faults: Faults) {
        if let Some(s) = self.state().servo(id) {
            s.faults = faults;
        }
    }

    /// Advances every servo by `dt_s` simulated seconds (for [`Clock::External`];
    /// with a wall clock it adds to the automatic advance).
    pub fn step(&self, dt_s: f64) {
        self.state().advance(dt_s);
    }

    /// When the goals were written (a Dynamixel Sync Write of Goal
    /// Position; an AK command frame to the first motor), as received, in
    /// order: the most recent [`MAX_GOAL_WRITES`].
    pub fn goal_write_times(&self) -> Vec<std::time::Instant> {
        self.state().goal_writes.clone()
    }

    /// What the emulator has done so far.
    pub fn counters(&self) -> EmuCounters {
        self.state().counters
    }

    /// Stops the thread (also done on drop).
    pub fn stop(mut self) {
        self.runner.stop();
    }
}
