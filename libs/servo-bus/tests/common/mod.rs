//! Helpers shared by the bus tests.

#![allow(dead_code)]

use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};

use uam_servo_bus::bus::{RetryPolicy, ServoBus};
use uam_servo_bus::transport::{CanCounters, CanTransport};
use uam_servo_bus::{CanFrame, JointReading, Result};

/// Generous timeouts: tests share two cores with other builds.
pub fn policy() -> RetryPolicy {
    RetryPolicy {
        reply_timeout: Duration::from_millis(25),
        retries: 2,
        silent_after: 3,
        probe_every: 5,
    }
}

/// Runs 100 Hz write+read cycles for `secs`; returns every cycle's readings.
pub fn run(bus: &mut dyn ServoBus, goals: &[f64], secs: f64) -> Vec<Vec<JointReading>> {
    let period = Duration::from_millis(10);
    let end = Instant::now() + Duration::from_secs_f64(secs);
    let mut all = Vec::new();
    let mut next = Instant::now();
    while Instant::now() < end {
        bus.write_goals(goals).unwrap();
        all.push(bus.read_states().unwrap().to_vec());
        next += period;
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    all
}

/// One end of an in-memory CAN bus between two parties.
pub struct MemCan {
    tx: Sender<CanFrame>,
    rx: Receiver<CanFrame>,
    counters: CanCounters,
}

/// Two connected ends.
pub fn mem_can_pair() -> (MemCan, MemCan) {
    let (a_tx, b_rx) = channel();
    let (b_tx, a_rx) = channel();
    let c = CanCounters::default();
    (
        MemCan {
            tx: a_tx,
            rx: a_rx,
            counters: c,
        },
        MemCan {
            tx: b_tx,
            rx: b_rx,
            counters: c,
        },
    )
}

impl CanTransport for MemCan {
    fn send(&mut self, frame: &CanFrame) -> Result<()> {
        self.counters.sent += 1;
        // A vanished peer is like an empty bus.
        let _ = self.tx.send(*frame);
        Ok(())
    }
    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>> {
        Ok(self
            .rx
            .recv_timeout(timeout)
            .ok()
            .inspect(|_| self.counters.received += 1))
    }
    fn discard_input(&mut self) -> Result<()> {
        while self.rx.try_recv().is_ok() {}
        Ok(())
    }
    fn counters(&self) -> CanCounters {
        self.counters
    }
}
