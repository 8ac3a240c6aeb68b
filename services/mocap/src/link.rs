//! The connection's life: reconnect backoff and the health it reports.

use std::collections::VecDeque;

use uam_msgs::ServiceState;
use uam_msgs::counters::Mocap as Counters;

/// First delay before a reconnection: 100 ms.
pub const FIRST_DELAY_NS: u64 = 100_000_000;
/// Longest delay between reconnections: 2 s.
pub const MAX_DELAY_NS: u64 = 2_000_000_000;
/// The window over which the frame rate and the untracked ratio are taken.
pub const WINDOW_NS: u64 = 1_000_000_000;
/// Samples kept in the window at most (10 kHz of both bodies).
const WINDOW_CAP: usize = 20_000;

/// Reconnection delays: 100 ms after a failure, doubling to 2 s; back to
/// 100 ms once a connection delivered a frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Backoff {
    delay_ns: u64,
}

impl Default for Backoff {
    fn default() -> Self {
        Backoff {
            delay_ns: FIRST_DELAY_NS,
        }
    }
}

impl Backoff {
    /// The delay before the next attempt after a failure, ns; doubles the one after.
    pub fn next_delay_ns(&mut self) -> u64 {
        let d = self.delay_ns;
        self.delay_ns = self.delay_ns.saturating_mul(2).min(MAX_DELAY_NS);
        d
    }

    /// A connection worked: the next failure waits [`FIRST_DELAY_NS`] again.
    pub fn reset(&mut self) {
        self.delay_ns = FIRST_DELAY_NS;
    }
}

/// What the service knows of its connection, for `health/mocap`.
#[derive(Debug, Clone)]
pub struct LinkHealth {
    kind: &'static str,
    host: String,
    connected: bool,
    last_error: Option<String>,
    last_short: Option<String>,
    /// (receipt ns, tracked) of the samples in the window, oldest first.
    window: VecDeque<(u64, bool)>,
    /// Whether each body's latest sample was tracked.
    latest_tracked: [Option<bool>; 2],
    /// The counters.
    pub counters: Counters,
}

impl LinkHealth {
    /// Not connected yet, to a `kind` server on `host`.
    pub fn new(kind: &'static str, host: &str) -> Self {
        LinkHealth {
            kind,
            host: host.to_string(),
            connected: false,
            last_error: None,
            last_short: None,
            // Its whole capacity at once: a sample never grows it.
            window: VecDeque::with_capacity(WINDOW_CAP),
            latest_tracked: [None; 2],
            counters: Counters::default(),
        }
    }

    /// Whether a connection is up.
    pub fn connected(&self) -> bool {
        self.connected
    }

    /// The last connection error, as logged.
    pub fn last_error(&self) -> Option<&str> {
        self.last_error.as_deref()
    }

    /// A connection was made.
    pub fn on_connected(&mut self) {
        self.connected = true;
        self.counters.connects += 1;
        self.latest_tracked = [None; 2];
    }

    /// A connection attempt failed with `why` (as logged; `short` for the
    /// health detail).
    pub fn on_connect_failed(&mut self, why: String, short: String) {
        self.connected = false;
        self.counters.connect_failures += 1;
        self.last_error = Some(why);
        self.last_short = Some(short);
    }

    /// The connection was lost with `why` (`short` for the detail);
    /// `decode_errors` is the lost client's count.
    pub fn on_lost(&mut self, why: String, short: String, decode_errors: u64) {
        self.connected = false;
        self.counters.disconnects += 1;
        self.counters.decode_errors += decode_errors;
        self.last_error = Some(why);
        self.last_short = Some(format!("lost: {short}"));
    }

    /// A pose of body `body` (0 body, 1 target) published at `now_ns`.
    pub fn on_published(&mut self, now_ns: u64, body: usize, tracked: bool, degenerate: bool) {
        self.counters.published += 1;
        self.counters.untracked += u64::from(!tracked);
        self.counters.degenerate += u64::from(degenerate);
        if let Some(t) = self.latest_tracked.get_mut(body) {
            *t = Some(tracked);
        }
        if self.window.len() >= WINDOW_CAP {
            self.window.pop_front();
        }
        self.window.push_back((now_ns, tracked));
    }

    /// A sample that was not published.
    pub fn on_dropped(&mut self) {
        self.counters.dropped += 1;
    }

    fn trim(&mut self, now_ns: u64) {
        while self
            .window
            .front()
            .is_some_and(|(t, _)| now_ns.saturating_sub(*t) > WINDOW_NS)
        {
            self.window.pop_front();
        }
    }

    /// Frames per second (samples of both bodies over two, as each mocap
    /// frame carries both) and the untracked fraction over the last second.
    pub fn rates(&mut self, now_ns: u64) -> (f64, f64) {
        self.trim(now_ns);
        let n = self.window.len();
        if n == 0 {
            return (0.0, 0.0);
        }
        let untracked = self.window.iter().filter(|(_, t)| !t).count();
        (n as f64 / 2.0, untracked as f64 / n as f64)
    }

    /// State and detail (kept short: health carries 48 bytes) at `now_ns`. Error while
    /// disconnected; Degraded while connected with no frame in the last
    /// second or with a body's latest sample untracked; Ok otherwise.
    pub fn report(&mut self, now_ns: u64) -> (ServiceState, String) {
        let (fps, untracked) = self.rates(now_ns);
        if !self.connected {
            let why = self.last_short.as_deref().unwrap_or("connecting");
            return (
                ServiceState::Error,
                format!("{} {} down: {why}", self.kind, self.host),
            );
        }
        let all_tracked = self.latest_tracked.iter().all(|t| *t == Some(true));
        let state = if fps > 0.0 && all_tracked {
            ServiceState::Ok
        } else {
            ServiceState::Degraded
        };
        let what = match self.latest_tracked {
            _ if fps == 0.0 => "no frames".to_string(),
            [Some(false), Some(false)] => "both untracked".to_string(),
            [Some(false), _] => "body untracked".to_string(),
            [_, Some(false)] => "target untracked".to_string(),
            _ => format!("{:.0}% untr", untracked * 100.0),
        };
        (
            state,
            format!("{} {} {fps:.0}fps {what}", self.kind, self.host),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn backoff_doubles_from_100_ms_to_2_s_and_resets() {
        let mut b = Backoff::default();
        let d: Vec<u64> = (0..7).map(|_| b.next_delay_ns() / MS).collect();
        assert_eq!(d, [100, 200, 400, 800, 1600, 2000, 2000]);
        b.reset();
        assert_eq!(b.next_delay_ns(), 100 * MS);
    }

    #[test]
    fn health_is_error_disconnected_degraded_untracked_ok_tracked() {
        let mut h = LinkHealth::new("vrpn", "10.0.0.5");
        let (s, d) = h.report(0);
        assert_eq!(
            (s, d.as_str()),
            (ServiceState::Error, "vrpn 10.0.0.5 down: connecting")
        );
        h.on_connect_failed("mocap.host = ...: refused".into(), "refused".into());
        let (s, d) = h.report(0);
        assert_eq!(
            (s, d.as_str()),
            (ServiceState::Error, "vrpn 10.0.0.5 down: refused")
        );
        assert_eq!(h.last_error(), Some("mocap.host = ...: refused"));
        h.on_connected();
        assert_eq!(h.report(0).0, ServiceState::Degraded, "no frames yet");
        // 100 frames of both bodies over one second, all tracked.
        for i in 0..100 {
            h.on_published(i * 10 * MS, 0, true, false);
            h.on_published(i * 10 * MS, 1, true, false);
        }
        let (s, d) = h.report(995 * MS);
        assert_eq!(
            (s, d.as_str()),
            (ServiceState::Ok, "vrpn 10.0.0.5 100fps 0% untr")
        );
        // The target is lost.
        h.on_published(1000 * MS, 1, false, false);
        let (s, d) = h.report(1000 * MS);
        assert_eq!(s, ServiceState::Degraded);
        assert!(d.ends_with("target untracked"), "{d}");
        // Silence for over a second: no frames, still connected.
        let (s, d) = h.report(3000 * MS);
        assert_eq!(
            (s, d.ends_with("no frames")),
            (ServiceState::Degraded, true),
            "{d}"
        );
        h.on_lost("connection reset".into(), "reset".into(), 3);
        let (s, d) = h.report(3000 * MS);
        assert_eq!(
            (s, d.as_str()),
            (ServiceState::Error, "vrpn 10.0.0.5 down: lost: reset")
        );
        let c = h.counters;
        assert_eq!(
            (
                c.published,
                c.untracked,
                c.connects,
                c.connect_failures,
                c.disconnects,
                c.decode_errors
            ),
            (201, 1, 1, 1, 1, 3)
        );
    }
}
