//! Keeping the MAVLink link's device: after a failure (a TELEM2 adapter
//! unplugged — its device node gone —, or reads or writes that fail three
//! times in a row) the link is reopened with
//! a doubling backoff; after `give_up_after_ns` without it the bridge exits
//! non-zero so that systemd restarts the unit and the journal says why.
//!
//! A plain state machine on the monotonic clock; the binary's receive thread
//! drives it.

/// Timing of [`LinkWatch`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkWatchConfig {
    /// Consecutive receive errors that mean the device is gone (3).
    pub errors_for_failure: u32,
    /// First wait before a reopen, ns (100 ms); doubles per failed attempt.
    pub initial_backoff_ns: u64,
    /// Longest wait between two reopen attempts, ns (2 s).
    pub max_backoff_ns: u64,
    /// Without the link this long: give up (exit), ns (`mavlink.link_timeout_ms`).
    pub give_up_after_ns: u64,
}

impl Default for LinkWatchConfig {
    fn default() -> Self {
        Self {
            errors_for_failure: 3,
            initial_backoff_ns: 100_000_000,
            max_backoff_ns: 2_000_000_000,
            give_up_after_ns: 10_000_000_000,
        }
    }
}

/// Whether the link is up, and what happened to it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkWatch {
    config: LinkWatchConfig,
    /// Down since, ns; `None` while up.
    down_since_ns: Option<u64>,
    next_try_ns: u64,
    backoff_ns: u64,
    consecutive_errors: u32,
    /// Failures seen (up → down).
    pub failures: u64,
    /// Successful reopens after a failure.
    pub reopens: u64,
    /// The last error, for health and the exit message.
    pub last_error: Option<String>,
}

impl LinkWatch {
    /// Up (the link was opened) or down since `now_ns` (the first open failed).
    pub fn new(config: LinkWatchConfig, up: bool, now_ns: u64) -> Self {
        Self {
            config,
            down_since_ns: (!up).then_some(now_ns),
            next_try_ns: now_ns.saturating_add(config.initial_backoff_ns),
            backoff_ns: config.initial_backoff_ns,
            consecutive_errors: 0,
            failures: u64::from(!up),
            reopens: 0,
            last_error: None,
        }
    }

    /// Whether the link is up.
    pub fn is_up(&self) -> bool {
        self.down_since_ns.is_none()
    }

    /// How long it has been down at `now_ns`, ns.
    pub fn down_for_ns(&self, now_ns: u64) -> Option<u64> {
        self.down_since_ns.map(|t| now_ns.saturating_sub(t))
    }

    /// A receive that worked (a message or a timeout).
    pub fn on_ok(&mut self) {
        self.consecutive_errors = 0;
    }

    /// A receive error; true when it takes the link down (close it).
    pub fn on_error(&mut self, now_ns: u64, error: String) -> bool {
        self.last_error = Some(error);
        if !self.is_up() {
            return false;
        }
        self.consecutive_errors += 1;
        if self.consecutive_errors < self.config.errors_for_failure {
            return false;
        }
        self.consecutive_errors = 0;
        self.failures += 1;
        self.down_since_ns = Some(now_ns);
        self.backoff_ns = self.config.initial_backoff_ns;
        self.next_try_ns = now_ns.saturating_add(self.backoff_ns);
        true
    }

    /// The device node is gone (a serial adapter unplugged: udev removed
    /// it): the link is down at once. True when this takes it down.
    pub fn on_device_missing(&mut self, now_ns: u64, error: String) -> bool {
        if !self.is_up() {
            return false;
        }
        self.consecutive_errors = self.config.errors_for_failure.saturating_sub(1);
        self.on_error(now_ns, error)
    }

    /// Whether to try reopening now.
    pub fn should_try(&self, now_ns: u64) -> bool {
        !self.is_up() && now_ns >= self.next_try_ns
    }

    /// A reopen attempt failed: wait twice as long (up to the maximum).
    pub fn on_open_failed(&mut self, now_ns: u64, error: String) {
        self.last_error = Some(error);
        self.backoff_ns = (self.backoff_ns.saturating_mul(2)).min(self.config.max_backoff_ns);
        self.next_try_ns = now_ns.saturating_add(self.backoff_ns);
    }

    /// The link was reopened.
    pub fn on_opened(&mut self) {
        if self.down_since_ns.take().is_some() {
            self.reopens += 1;
        }
        self.consecutive_errors = 0;
        self.backoff_ns = self.config.initial_backoff_ns;
    }

    /// Down for longer than the configured time: give up.
    pub fn expired(&self, now_ns: u64) -> bool {
        self.down_for_ns(now_ns)
            .is_some_and(|d| d > self.config.give_up_after_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn errors_take_it_down_reopen_backs_off_and_it_gives_up() {
        let cfg = LinkWatchConfig {
            give_up_after_ns: 5_000 * MS,
            ..LinkWatchConfig::default()
        };
        let mut w = LinkWatch::new(cfg, true, 0);
        assert!(!w.on_error(10 * MS, "EIO".into()));
        w.on_ok();
        assert!(!w.on_error(20 * MS, "EIO".into()));
        assert!(!w.on_error(30 * MS, "EIO".into()));
        assert!(w.on_error(40 * MS, "EIO".into()), "third in a row");
        assert!(!w.is_up() && w.failures == 1);
        assert!(!w.should_try(139 * MS));
        assert!(w.should_try(140 * MS));
        w.on_open_failed(140 * MS, "ENOENT".into());
        assert!(!w.should_try(339 * MS) && w.should_try(340 * MS), "200 ms");
        for _ in 0..10 {
            w.on_open_failed(340 * MS, "ENOENT".into());
        }
        assert!(
            w.should_try(2_340 * MS) && !w.should_try(2_339 * MS),
            "capped at 2 s"
        );
        assert!(!w.expired(5_040 * MS) && w.expired(5_041 * MS));
        w.on_opened();
        assert!(w.is_up() && w.reopens == 1 && !w.expired(60_000 * MS));
        assert!(w.on_device_missing(61_000 * MS, "gone".into()), "at once");
        assert!(!w.is_up() && w.failures == 2);
        // Down from the start (the first open failed) counts from then.
        let w = LinkWatch::new(cfg, false, 1_000 * MS);
        assert!(w.should_try(1_100 * MS) && w.expired(6_001 * MS));
    }
}
