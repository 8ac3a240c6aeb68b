//! The receive thread: connects, polls the protocol client, publishes the
//! poses, reconnects with backoff. It has an IPC node of its own (iceoryx2
//! ports stay on the thread that made them); the main thread keeps the
//! wait loop, health and sd_notify.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use uam_mocap::{Backoff, LinkHealth, SampleOut, Settings};
use uam_mocap_proto::{BodySample, MocapClient};
use uam_msgs::topics;
use uam_runtime::{Clock, ClockMode, Ipc, mono_ns};

/// How long one poll of the client may wait: also how quickly a stop is seen.
const POLL: Duration = Duration::from_millis(50);
/// An unchanged connection error is logged again after this long.
const RELOG: Duration = Duration::from_secs(30);

/// What the thread needs.
pub struct Rx {
    /// The mocap settings.
    pub settings: Settings,
    /// The stack's IPC prefix.
    pub prefix: String,
    /// Monotonic or sim clock.
    pub clock: ClockMode,
    /// Sim-clock tick, ns.
    pub sim_tick_ns: u64,
    /// Health shared with the main thread.
    pub health: Arc<Mutex<LinkHealth>>,
    /// Set by the main thread to stop.
    pub stop: Arc<AtomicBool>,
}

fn lock(h: &Mutex<LinkHealth>) -> MutexGuard<'_, LinkHealth> {
    h.lock().unwrap_or_else(|p| p.into_inner())
}

/// Logs connection errors once per change, and an unchanged one again
/// every [`RELOG`].
#[derive(Default)]
struct ErrorLog {
    last: Option<(String, Instant, u64)>,
}

impl ErrorLog {
    fn failed(&mut self, why: &str) {
        match &mut self.last {
            Some((text, at, n)) if text == why => {
                *n += 1;
                if at.elapsed() >= RELOG {
                    tracing::error!("{why} (still, {n} attempts)");
                    *at = Instant::now();
                }
            }
            _ => {
                tracing::error!("{why}");
                self.last = Some((why.to_string(), Instant::now(), 1));
            }
        }
    }

    fn clear(&mut self) {
        self.last = None;
    }
}

/// Runs until `stop` is set.
pub fn run(rx: Rx) -> anyhow::Result<()> {
    let Rx {
        settings,
        prefix,
        clock,
        sim_tick_ns,
        health,
        stop,
    } = rx;
    let ipc = Ipc::new(&uam_runtime::node_name(&prefix, "mocap-rx"), &prefix)?;
    let mut pubs = [
        ipc.publisher(&topics::MOCAP_BODY)?,
        ipc.publisher(&topics::MOCAP_TARGET)?,
    ];
    let mut clock = match clock {
        ClockMode::Monotonic => Clock::monotonic(),
        ClockMode::Sim => Clock::sim(ipc.subscriber(&topics::SIM_CLOCK)?, sim_tick_ns),
    };
    let mut out = SampleOut::new(&settings);
    let mut backoff = Backoff::default();
    let mut errors = ErrorLog::default();
    let mut client: Option<Box<dyn MocapClient>> = None;
    let mut delivered = false;
    let mut next_attempt = Instant::now();
    let mut buf: Vec<BodySample> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let Some(c) = client.as_mut() else {
            let now = Instant::now();
            if now < next_attempt {
                std::thread::sleep((next_attempt - now).min(POLL));
                continue;
            }
            match settings.connect() {
                Ok(c) => {
                    tracing::info!(
                        "connected to the {} server ({})",
                        settings.kind.name(),
                        settings.address_keys()
                    );
                    errors.clear();
                    lock(&health).on_connected();
                    client = Some(c);
                    delivered = false;
                }
                Err(e) => {
                    let why = settings.explain_connect_error(&e);
                    errors.failed(&why);
                    lock(&health).on_connect_failed(why, settings.short_reason(&e));
                    next_attempt = Instant::now() + Duration::from_nanos(backoff.next_delay_ns());
                }
            }
            continue;
        };
        buf.clear();
        let result = c.poll(POLL, &mut buf);
        let mono = mono_ns();
        let now = clock.now_ns();
        let speed = clock.speed();
        if !buf.is_empty() && !delivered {
            delivered = true;
            backoff.reset();
        }
        {
            let mut h = lock(&health);
            for s in &buf {
                out.publish(&mut pubs, &mut h, s, now, mono, speed);
            }
        }
        if let Err(e) = result {
            let why = settings.explain_lost(&e);
            tracing::warn!("{why}; reconnecting");
            lock(&health).on_lost(why, settings.short_reason(&e), c.stats().decode_errors);
            client = None;
            next_attempt = Instant::now() + Duration::from_nanos(backoff.next_delay_ns());
        }
    }
    if let Some(c) = client {
        lock(&health).counters.decode_errors += c.stats().decode_errors;
    }
    Ok(())
}
