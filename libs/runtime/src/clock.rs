//! Monotonic and sim clocks behind one interface.

use crate::ports::Subscriber;
use uam_msgs::SimClock;

/// `CLOCK_MONOTONIC` in ns: the time base of every latency trace, comparable
/// between processes of one machine.
pub fn mono_ns() -> u64 {
    match nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC) {
        Ok(ts) => ts.tv_sec() as u64 * 1_000_000_000 + ts.tv_nsec() as u64,
        Err(_) => 0,
    }
}

/// Which clock a service takes its stamps and timers from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Default)]
pub enum ClockMode {
    /// `CLOCK_MONOTONIC`.
    #[default]
    Monotonic,
    /// The simulator's `sim/clock` topic.
    Sim,
}

/// A clock: monotonic time, or the simulator's time interpolated between its
/// 1 kHz ticks with the monotonic clock (and frozen one tick ahead when the
/// simulator stalls).
pub struct Clock {
    sim: Option<SimSource>,
}

struct SimSource {
    sub: Subscriber<SimClock>,
    last: Option<SimClock>,
    tick_ns: u64,
}

impl Clock {
    /// The monotonic clock.
    pub fn monotonic() -> Self {
        Clock { sim: None }
    }

    /// The sim clock read from `sub`; `tick_ns` is the sim-time period of its ticks.
    pub fn sim(sub: Subscriber<SimClock>, tick_ns: u64) -> Self {
        Clock {
            sim: Some(SimSource {
                sub,
                last: None,
                tick_ns,
            }),
        }
    }

    /// True in sim-clock mode.
    pub fn is_sim(&self) -> bool {
        self.sim.is_some()
    }

    fn refresh(&mut self) {
        if let Some(s) = &mut self.sim {
            while let Some(m) = s.sub.receive() {
                s.last = Some(m.msg);
            }
        }
    }

    /// Now, ns: monotonic, or sim time. `None` in sim mode before the first tick.
    pub fn now_ns(&mut self) -> Option<u64> {
        self.refresh();
        match &self.sim {
            None => Some(mono_ns()),
            Some(s) => s.last.map(|c| {
                let wall = mono_ns().saturating_sub(c.header.trace.origin_ns) as f64;
                let ahead = (wall * c.speed.max(0.0)) as u64;
                c.sim_ns + ahead.min(s.tick_ns)
            }),
        }
    }

    /// Sim seconds per wall second (1 for the monotonic clock).
    pub fn speed(&mut self) -> f64 {
        self.refresh();
        match &self.sim {
            None => 1.0,
            Some(s) => s.last.map_or(1.0, |c| c.speed.max(1e-3)),
        }
    }

    /// False once the simulator said it has ended.
    pub fn running(&mut self) -> bool {
        self.refresh();
        match &self.sim {
            None => true,
            Some(s) => s.last.is_none_or(|c| c.running != 0),
        }
    }
}
