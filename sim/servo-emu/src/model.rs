//! The servo plant of the emulators, and injectable faults.

/// A position servo: first-order response to its goal with a velocity cap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoModel {
    /// Shaft angle, rad.
    pub position_rad: f64,
    /// Shaft rate over the last step, rad/s.
    pub velocity_radps: f64,
    /// Goal angle, rad.
    pub goal_rad: f64,
    /// True while the servo drives towards its goal (torque on / kp > 0).
    pub enabled: bool,
    /// Time constant of the response, s.
    pub tau_s: f64,
    /// Largest rate, rad/s.
    pub max_velocity_radps: f64,
    /// Something in the way (an object between a gripper's jaws): the
    /// shaft cannot pass `at` rad coming from the side `side` (+1: from
    /// above, −1: from below). `None`: free.
    pub block: Option<Block>,
    /// The shaft stands at the block with its goal beyond it: it pushes.
    pub blocked: bool,
}

/// An obstacle on a servo's travel (see [`ServoModel::block`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block {
    /// Where the shaft stops, rad.
    pub at_rad: f64,
    /// The side the shaft comes from: the sign of `position − at` when the
    /// obstacle was put there.
    pub side: f64,
}

impl ServoModel {
    /// A servo at rest at `position_rad`, torque off.
    pub fn new(position_rad: f64, tau_s: f64, max_velocity_radps: f64) -> Self {
        Self {
            position_rad,
            velocity_radps: 0.0,
            goal_rad: position_rad,
            enabled: false,
            tau_s,
            max_velocity_radps,
            block: None,
            blocked: false,
        }
    }

    /// Puts an obstacle at `at_rad` on the shaft's way from where it is
    /// now (`None` removes it). A shaft already at `at_rad` is taken as
    /// coming from the side of its goal's opposite.
    pub fn set_block(&mut self, at_rad: Option<f64>) {
        self.block = at_rad.filter(|a| a.is_finite()).map(|at_rad| {
            let d = self.position_rad - at_rad;
            let side = if d != 0.0 {
                d.signum()
            } else {
                -(self.goal_rad - at_rad).signum()
            };
            Block { at_rad, side }
        });
        self.blocked = false;
    }

    /// Advances by `dt` seconds: `x += clamp((goal − x)(1 − e^(−dt/τ)), ±v_max·dt)`.
    pub fn step(&mut self, dt: f64) {
        if !(dt > 0.0 && dt.is_finite()) {
            return;
        }
        if !self.enabled {
            self.velocity_radps = 0.0;
            self.blocked = false;
            return;
        }
        let alpha = if self.tau_s > 0.0 {
            1.0 - (-dt / self.tau_s).exp()
        } else {
            1.0
        };
        let cap = self.max_velocity_radps.abs() * dt;
        let dx = ((self.goal_rad - self.position_rad) * alpha).clamp(-cap, cap);
        let mut next = self.position_rad + dx;
        self.blocked = false;
        if let Some(b) = self.block
            && b.side != 0.0
            && (next - b.at_rad) * b.side <= 0.0
            && (self.goal_rad - b.at_rad) * b.side < 0.0
        {
            next = b.at_rad;
            self.blocked = true;
        }
        self.velocity_radps = (next - self.position_rad) / dt;
        self.position_rad = next;
    }
}

/// Faults injected into one emulated servo's answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Faults {
    /// The servo neither executes nor answers (as if disconnected).
    pub silent: bool,
    /// Every n-th answer is corrupted (Dynamixel: a CRC bit flipped; SLCAN:
    /// a hex digit replaced). 0 = never.
    pub corrupt_every: u32,
    /// Every n-th answer is preceded by garbage bytes. 0 = never.
    pub garbage_every: u32,
    /// Number of garbage bytes.
    pub garbage_len: usize,
}

impl Faults {
    /// No faults.
    pub fn none() -> Self {
        Self::default()
    }

    /// A silent servo.
    pub fn silent() -> Self {
        Self {
            silent: true,
            ..Self::default()
        }
    }

    /// Every n-th answer corrupted.
    pub fn corrupt_every(n: u32) -> Self {
        Self {
            corrupt_every: n,
            ..Self::default()
        }
    }

    /// `len` garbage bytes before every n-th answer.
    pub fn garbage_every(n: u32, len: usize) -> Self {
        Self {
            garbage_every: n,
            garbage_len: len,
            ..Self::default()
        }
    }

    pub(crate) fn hits(every: u32, count: u64) -> bool {
        every > 0 && count.is_multiple_of(u64::from(every))
    }
}

/// What an emulator has done, for tests to check that faults were injected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmuCounters {
    /// Requests (packets or frames) received and understood.
    pub requests: u64,
    /// Answers sent.
    pub replies: u64,
    /// Answers corrupted on purpose.
    pub corrupted: u64,
    /// Garbage bursts sent.
    pub garbage_bursts: u64,
    /// Received input that could not be decoded.
    pub bad_input: u64,
}

/// A small deterministic generator for garbage bytes (xorshift64).
#[derive(Debug, Clone)]
pub(crate) struct Noise(u64);

impl Noise {
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed | 1)
    }

    pub(crate) fn next_byte(&mut self) -> u8 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 24) as u8
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_with_velocity_cap() {
        let mut s = ServoModel::new(0.0, 0.05, 2.0);
        s.goal_rad = 1.0;
        s.step(0.01);
        assert_eq!(s.position_rad, 0.0, "torque off: no motion");
        s.enabled = true;
        s.step(0.01);
        // Uncapped first-order step would be 1 − e^(−0.2) ≈ 0.18; the cap is 0.02.
        assert!((s.position_rad - 0.02).abs() < 1e-12);
        assert!((s.velocity_radps - 2.0).abs() < 1e-9);
        for _ in 0..300 {
            s.step(0.01);
        }
        assert!((s.position_rad - 1.0).abs() < 1e-6);
        // Near the goal the response is first order (uncapped).
        s.goal_rad = 1.01;
        s.step(0.05);
        let expect = 1.0 + 0.01 * (1.0 - (-1.0f64).exp());
        assert!((s.position_rad - expect).abs() < 1e-6);
    }

    #[test]
    fn fault_schedule() {
        assert!(!Faults::hits(0, 0));
        assert!(Faults::hits(3, 3) && !Faults::hits(3, 4));
    }
}
