//! The pace of the sim clock: sim time from the monotonic clock at a speed
//! factor that may change while the run goes on.
//!
//! While a service of the stack is down and starting again, the launcher
//! asks for real time ([`real_time_signal`]; [`run_speed_signal`] goes back
//! to the run's speed): a
//! process start takes wall time, and at a high speed factor it would last
//! several times longer in sim time than on the vehicle. At real time the
//! plant sees the outage it would see in flight.

/// The signal that asks for real time: `SIGRTMIN+1` (real-time signals
/// queue, so a quick down-and-up is never merged into one; SIGUSR1 is
/// taken by iceoryx2's signal handler).
pub fn real_time_signal() -> i32 {
    libc::SIGRTMIN() + 1
}

/// The signal that goes back to the run's speed: `SIGRTMIN+2`.
pub fn run_speed_signal() -> i32 {
    libc::SIGRTMIN() + 2
}

/// Sim time as a function of monotonic time, continuous across speed changes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pace {
    mono0: u64,
    sim0: u64,
    speed: f64,
}

impl Pace {
    /// Sim time `sim_ns` at monotonic `mono_ns`, advancing at `speed`.
    pub fn new(mono_ns: u64, sim_ns: u64, speed: f64) -> Self {
        Pace {
            mono0: mono_ns,
            sim0: sim_ns,
            speed,
        }
    }

    /// Sim time at monotonic `mono_ns`.
    pub fn sim_at(&self, mono_ns: u64) -> u64 {
        self.sim0 + (mono_ns.saturating_sub(self.mono0) as f64 * self.speed) as u64
    }

    /// The current speed factor.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// From monotonic `mono_ns` on, advance at `speed`; sim time goes on
    /// from where it is (no jump).
    pub fn set_speed(&mut self, mono_ns: u64, speed: f64) {
        if speed != self.speed {
            *self = Pace::new(mono_ns, self.sim_at(mono_ns), speed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_change_of_speed_keeps_sim_time_continuous() {
        let mut p = Pace::new(1_000, 0, 5.0);
        assert_eq!(p.sim_at(1_000 + 100), 500);
        p.set_speed(1_000 + 100, 1.0);
        assert_eq!(p.sim_at(1_000 + 100), 500);
        assert_eq!(p.sim_at(1_000 + 300), 700);
        p.set_speed(1_000 + 300, 5.0);
        assert_eq!(p.sim_at(1_000 + 400), 1_200);
        assert_eq!(p.speed(), 5.0);
    }
}
