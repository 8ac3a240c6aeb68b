//! The restart policy of each service, read from its shipped systemd unit
//! (`systemd/uam-*.service`), so that SITL supervises the services exactly
//! as the vehicle's systemd does and the two cannot drift apart.

use std::process::ExitStatus;
use std::time::Duration;

/// `Restart=` of a unit (the values the stack uses; others are refused).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Restart {
    /// `no`: never restarted.
    No,
    /// `on-failure`: restarted after a non-zero exit, a signal other than
    /// SIGHUP, SIGINT, SIGTERM or SIGPIPE, or a watchdog timeout.
    OnFailure,
    /// `always`: restarted whenever it ends.
    Always,
}

/// How a supervised process ended, as systemd tells them apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// It exited or was killed by a signal.
    Exited(ExitStatus),
    /// Its watchdog expired and the supervisor killed it.
    Watchdog,
    /// READY=1 did not come within `TimeoutStartSec=` and it was killed.
    Timeout,
}

impl Ending {
    /// systemd's "clean" ending: exit status 0, or one of SIGHUP, SIGINT,
    /// SIGTERM, SIGPIPE (`systemd.service(5)`, table of `Restart=`).
    pub fn clean(self) -> bool {
        use std::os::unix::process::ExitStatusExt;
        match self {
            Ending::Watchdog | Ending::Timeout => false,
            Ending::Exited(st) => match (st.code(), st.signal()) {
                (Some(c), _) => c == 0,
                (None, Some(s)) => [1, 2, 13, 15].contains(&s),
                _ => false,
            },
        }
    }
}

/// A unit's supervision settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    /// The unit's name (`uam-planner.service`).
    pub unit: String,
    /// `Restart=`.
    pub restart: Restart,
    /// `RestartSec=`: the wait before a restart.
    pub restart_sec: Duration,
    /// `StartLimitIntervalSec=`.
    pub start_limit_interval: Duration,
    /// `StartLimitBurst=`: more starts than this within the interval and
    /// the unit is given up on.
    pub start_limit_burst: u32,
    /// `WatchdogSec=` (`None`: no watchdog).
    pub watchdog: Option<Duration>,
    /// `TimeoutStartSec=`: READY=1 must come within it.
    pub timeout_start: Duration,
    /// `TimeoutStopSec=`: the grace after SIGTERM (and after the watchdog's
    /// SIGABRT) before SIGKILL.
    pub timeout_stop: Duration,
    /// `RestartPreventExitStatus=`: exit statuses never restarted (only
    /// numbers are read; signal names are ignored).
    pub restart_prevent_exit_status: Vec<i32>,
}

/// Why a unit file could not be read as a policy; each names the unit and key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PolicyError {
    /// No unit is shipped for the service.
    #[error("no unit file is shipped for `{0}`")]
    NoUnit(String),
    /// A value that does not parse.
    #[error("{unit}: {key}={value}: {why}")]
    BadValue {
        /// The unit.
        unit: String,
        /// The key.
        key: String,
        /// Its value.
        value: String,
        /// What is wrong.
        why: String,
    },
}

/// The shipped units of the services, built into the binary.
const UNITS: [(&str, &str); 7] = [
    (
        "uam-recorder",
        include_str!("../../../systemd/uam-recorder.service"),
    ),
    (
        "uam-zenoh-bridge",
        include_str!("../../../systemd/uam-zenoh-bridge.service"),
    ),
    (
        "uam-mocap",
        include_str!("../../../systemd/uam-mocap.service"),
    ),
    (
        "uam-estimator",
        include_str!("../../../systemd/uam-estimator.service"),
    ),
    (
        "uam-planner",
        include_str!("../../../systemd/uam-planner.service"),
    ),
    (
        "uam-arm-driver",
        include_str!("../../../systemd/uam-arm-driver.service"),
    ),
    (
        "uam-mavlink-bridge",
        include_str!("../../../systemd/uam-mavlink-bridge.service"),
    ),
];

/// A systemd time span (`systemd.time(7)`): `500ms`, `1s`, `1min 30s`; a
/// bare number is seconds; `infinity` is `None`.
pub fn time_span(s: &str) -> Result<Option<Duration>, String> {
    let s = s.trim();
    if s == "infinity" {
        return Ok(None);
    }
    if let Ok(secs) = s.parse::<f64>() {
        return if secs.is_finite() && secs >= 0.0 {
            Ok(Some(Duration::from_secs_f64(secs)))
        } else {
            Err("must be a time span ≥ 0".into())
        };
    }
    humantime::parse_duration(s)
        .map(Some)
        .map_err(|e| format!("not a time span ({e})"))
}

impl Policy {
    /// The policy of the shipped unit of `service` (`uam-planner`).
    pub fn shipped(service: &str) -> Result<Policy, PolicyError> {
        let text = UNITS
            .iter()
            .find(|(n, _)| *n == service)
            .map(|(_, t)| *t)
            .ok_or_else(|| PolicyError::NoUnit(service.into()))?;
        Policy::parse(&format!("{service}.service"), text)
    }

    /// The policy in the text of a unit file; missing keys take systemd's
    /// defaults (`Restart=no`, `RestartSec=100ms`, 10 s / 5 starts, no
    /// watchdog, 90 s start and stop timeouts).
    pub fn parse(unit: &str, text: &str) -> Result<Policy, PolicyError> {
        let mut p = Policy {
            unit: unit.into(),
            restart: Restart::No,
            restart_sec: Duration::from_millis(100),
            start_limit_interval: Duration::from_secs(10),
            start_limit_burst: 5,
            watchdog: None,
            timeout_start: Duration::from_secs(90),
            timeout_stop: Duration::from_secs(90),
            restart_prevent_exit_status: Vec::new(),
        };
        let mut section = String::new();
        for line in text.lines() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
                continue;
            }
            if line.starts_with('[') {
                section = line.trim_matches(['[', ']']).to_string();
                continue;
            }
            let Some((key, value)) = line.split_once('=') else {
                continue;
            };
            let (key, value) = (key.trim(), value.trim());
            let bad = |why: String| PolicyError::BadValue {
                unit: unit.into(),
                key: key.into(),
                value: value.into(),
                why,
            };
            let span = || time_span(value).map_err(bad);
            let finite = || span()?.ok_or_else(|| bad("must be finite".into()));
            match (section.as_str(), key) {
                ("Unit", "StartLimitIntervalSec") => p.start_limit_interval = finite()?,
                ("Unit", "StartLimitBurst") => {
                    p.start_limit_burst = value
                        .parse()
                        .map_err(|_| bad("not a whole number".into()))?
                }
                ("Service", "Restart") => {
                    p.restart = match value {
                        "no" => Restart::No,
                        "on-failure" => Restart::OnFailure,
                        "always" => Restart::Always,
                        v => {
                            return Err(bad(format!(
                                "`{v}` is not supported here (no, on-failure, always)"
                            )));
                        }
                    }
                }
                ("Service", "RestartSec") => p.restart_sec = finite()?,
                ("Service", "WatchdogSec") => p.watchdog = span()?.filter(|d| !d.is_zero()),
                ("Service", "TimeoutStartSec") => p.timeout_start = finite()?,
                ("Service", "TimeoutStopSec") => p.timeout_stop = finite()?,
                ("Service", "RestartPreventExitStatus") => {
                    // An empty assignment resets the list, as in systemd.
                    if value.is_empty() {
                        p.restart_prevent_exit_status.clear();
                    }
                    for v in value.split_whitespace() {
                        if let Ok(code) = v.parse::<i32>() {
                            p.restart_prevent_exit_status.push(code);
                        }
                    }
                }
                _ => {}
            }
        }
        Ok(p)
    }

    /// Whether a process that ended so is restarted.
    pub fn restarts_after(&self, ending: Ending) -> bool {
        if let Ending::Exited(st) = ending
            && st
                .code()
                .is_some_and(|c| self.restart_prevent_exit_status.contains(&c))
        {
            return false;
        }
        match self.restart {
            Restart::No => false,
            Restart::Always => true,
            Restart::OnFailure => !ending.clean(),
        }
    }
}

/// The starts of one unit, for its start limit.
#[derive(Debug, Clone, Default)]
pub struct StartLimit {
    starts: Vec<std::time::Instant>,
}

impl StartLimit {
    /// Records a start at `now`; `false` when it would be the
    /// (burst + 1)-th start within the interval: systemd refuses it and the
    /// unit fails for good.
    pub fn admit(&mut self, p: &Policy, now: std::time::Instant) -> bool {
        self.starts
            .retain(|t| now.duration_since(*t) < p.start_limit_interval);
        if self.starts.len() >= p.start_limit_burst as usize {
            return false;
        }
        self.starts.push(now);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::process::ExitStatusExt;
    use std::time::Instant;

    /// The control path and the recorder: every one restarted after any exit.
    const ALWAYS: [&str; 6] = [
        "uam-recorder",
        "uam-mocap",
        "uam-estimator",
        "uam-planner",
        "uam-arm-driver",
        "uam-mavlink-bridge",
    ];

    #[test]
    fn the_shipped_units_restart_always_after_half_a_second_with_a_one_second_watchdog() {
        for s in ALWAYS {
            let p = Policy::shipped(s).unwrap();
            assert_eq!(p.restart, Restart::Always, "{s}");
            assert_eq!(p.restart_sec, Duration::from_millis(500), "{s}");
            assert_eq!(p.start_limit_interval, Duration::from_secs(60), "{s}");
            assert_eq!(p.start_limit_burst, 5, "{s}");
            assert_eq!(p.watchdog, Some(Duration::from_secs(1)), "{s}");
            assert_eq!(p.timeout_start, Duration::from_secs(10), "{s}");
            assert_eq!(p.timeout_stop, Duration::from_secs(5), "{s}");
        }
        assert!(matches!(
            Policy::shipped("uam-simulator"),
            Err(PolicyError::NoUnit(_))
        ));
        // The Zenoh bridge is telemetry, off the control path.
        let z = Policy::shipped("uam-zenoh-bridge").unwrap();
        assert_eq!(z.restart, Restart::OnFailure);
    }

    #[test]
    fn under_always_a_clean_exit_and_an_external_sigterm_restart_too() {
        let exit = |c: i32| Ending::Exited(ExitStatus::from_raw(c << 8));
        let signal = |s: i32| Ending::Exited(ExitStatus::from_raw(s));
        for s in ALWAYS {
            let p = Policy::shipped(s).unwrap();
            // `kill -TERM`: a clean ending, exit 0 or death by SIGTERM.
            assert!(exit(0).clean() && signal(15).clean());
            assert!(p.restarts_after(exit(0)), "{s}: exit 0");
            assert!(p.restarts_after(signal(15)), "{s}: SIGTERM");
            assert!(p.restarts_after(signal(2)), "{s}: SIGINT");
            assert!(p.restarts_after(exit(1)), "{s}: exit 1");
            assert!(p.restarts_after(signal(9)), "{s}: SIGKILL");
            assert!(p.restarts_after(Ending::Watchdog), "{s}: watchdog");
            assert!(p.restarts_after(Ending::Timeout), "{s}: start timeout");
        }
        // uam-mocap's status 2 (no mocap configured) stays down under always
        // too, as systemd reads RestartPreventExitStatus= whatever Restart= is.
        let m = Policy::shipped("uam-mocap").unwrap();
        assert!(!m.restarts_after(exit(2)));
        // The same text under on-failure does not restart a clean exit.
        let f = Policy::parse("x.service", "[Service]\nRestart=on-failure\n").unwrap();
        assert!(!f.restarts_after(exit(0)) && !f.restarts_after(signal(15)));
    }

    #[test]
    fn keys_in_the_wrong_section_comments_and_defaults_are_as_systemd_reads_them() {
        let p = Policy::parse(
            "x.service",
            "[Unit]\nRestartSec=9s\n# Restart=always\n[Service]\nRestart=always\nWatchdogSec=0\n",
        )
        .unwrap();
        assert_eq!(p.restart, Restart::Always);
        assert_eq!(p.restart_sec, Duration::from_millis(100));
        assert_eq!(p.watchdog, None);
        let p = Policy::parse(
            "x.service",
            "[Service]\nRestartSec=1min 30s\nTimeoutStopSec=2\n",
        )
        .unwrap();
        assert_eq!(p.restart_sec, Duration::from_secs(90));
        assert_eq!(p.timeout_stop, Duration::from_secs(2));
        let e = Policy::parse("x.service", "[Service]\nRestart=on-watchdog\n").unwrap_err();
        assert!(
            e.to_string().contains("x.service: Restart=on-watchdog"),
            "{e}"
        );
        let e = Policy::parse("x.service", "[Unit]\nStartLimitBurst=many\n").unwrap_err();
        assert!(e.to_string().contains("StartLimitBurst=many"), "{e}");
    }

    #[test]
    fn on_failure_restarts_after_a_crash_a_kill_or_the_watchdog_but_not_a_clean_stop() {
        let p = Policy::parse(
            "x.service",
            "[Service]\nRestart=on-failure\nRestartPreventExitStatus=\n",
        )
        .unwrap();
        let exit = |c: i32| Ending::Exited(ExitStatus::from_raw(c << 8));
        let signal = |s: i32| Ending::Exited(ExitStatus::from_raw(s));
        assert!(!p.restarts_after(exit(0)));
        assert!(p.restarts_after(exit(1)));
        assert!(p.restarts_after(signal(9)));
        assert!(p.restarts_after(signal(6)));
        assert!(!p.restarts_after(signal(15)));
        assert!(!p.restarts_after(signal(2)));
        assert!(p.restarts_after(Ending::Watchdog));
        assert!(p.restart_prevent_exit_status.is_empty());
        assert!(p.restarts_after(exit(2)));
        // uam-mocap's unit: status 2 (no mocap configured) is not restarted.
        let m = Policy::shipped("uam-mocap").unwrap();
        assert_eq!(m.restart_prevent_exit_status, vec![2]);
        assert!(!m.restarts_after(exit(2)));
        assert!(m.restarts_after(exit(0)));
        assert!(m.restarts_after(exit(1)));
        assert!(m.restarts_after(signal(9)));
        let r = Policy::parse(
            "x.service",
            "[Service]\nRestartPreventExitStatus=3 SIGKILL 4\nRestartPreventExitStatus=5\n",
        )
        .unwrap();
        assert_eq!(r.restart_prevent_exit_status, vec![3, 4, 5]);
    }

    #[test]
    fn the_start_limit_refuses_the_start_after_the_burst_within_the_interval() {
        let p = Policy::shipped("uam-planner").unwrap();
        let mut l = StartLimit::default();
        let t0 = Instant::now();
        for i in 0..5 {
            assert!(l.admit(&p, t0 + Duration::from_secs(i)), "start {i}");
        }
        assert!(!l.admit(&p, t0 + Duration::from_secs(10)));
        // Once the first starts fall out of the interval, starts are admitted again.
        assert!(l.admit(&p, t0 + Duration::from_secs(61)));
    }
}
