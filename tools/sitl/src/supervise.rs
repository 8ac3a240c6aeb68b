//! Supervision of the services as their shipped units say ([`Policy`]): a
//! service that ends is restarted after `RestartSec=` when its `Restart=`
//! asks for it, until its start limit is hit; a restart requested by the
//! operator (`systemctl restart`, the `restart:` fault) is immediate.
//!
//! A unit that is given up on (its start limit hit, or an ending its policy
//! does not restart) either ends the run ([`GiveUp::EndRun`], `uam sitl`:
//! the mission cannot be judged without it) or is reported and left down
//! while the others go on ([`GiveUp::KeepOthers`], `uam launch`): what
//! systemd does with `uam.target`, whose services are only `PartOf=` it
//! and require none of each other, so a failed one stops nothing else.
//!
//! Everything here is wall time, as on the vehicle. In SITL the launcher
//! asks the simulator for real time while a service is down
//! ([`Supervisor::any_down`]), so that the plant sees the outage it would
//! see in flight, however fast the run goes otherwise.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::Result;
use nix::sys::signal::Signal;
use uam_record::RestartRecord;

use crate::children::{Children, Death};
use crate::policy::{Policy, StartLimit};

/// What a unit given up on does to the rest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GiveUp {
    /// [`Supervisor::tick`] returns the death: the run ends.
    #[default]
    EndRun,
    /// The unit is reported ([`Supervisor::failed`], an event line) and
    /// stays down; the others go on.
    KeepOthers,
}

struct Service {
    name: String,
    policy: Policy,
    limit: StartLimit,
    /// A requested restart: SIGTERM sent at.
    term_sent: Option<Instant>,
    /// The supervisor sent it a signal that ends it (a fault's SIGTERM or
    /// SIGKILL): going down, though its end is not seen yet.
    ending: bool,
    /// Due time of a scheduled restart.
    restart_due: Option<Instant>,
    /// While down or starting again: when its end was seen, its record's index.
    down: Option<(Instant, usize)>,
}

/// The supervised children: the services under their policies, and any
/// other child (the simulator) whose end is final.
pub struct Supervisor {
    kids: Children,
    services: Vec<Service>,
    records: Vec<RestartRecord>,
    events: Vec<String>,
    give_up: GiveUp,
    failed: Vec<Death>,
}

impl Supervisor {
    /// Supervises `kids`.
    pub fn new(kids: Children) -> Self {
        Supervisor {
            kids,
            services: Vec::new(),
            records: Vec::new(),
            events: Vec::new(),
            give_up: GiveUp::EndRun,
            failed: Vec::new(),
        }
    }

    /// Sets what a unit given up on does to the rest.
    pub fn with_give_up(mut self, g: GiveUp) -> Self {
        self.give_up = g;
        self
    }

    /// The units given up on so far ([`GiveUp::KeepOthers`]), each with
    /// its last death.
    pub fn failed(&self) -> &[Death] {
        &self.failed
    }

    /// The services still supervised (running, or to be started again).
    pub fn supervised(&self) -> Vec<&str> {
        self.services.iter().map(|s| s.name.as_str()).collect()
    }

    /// A service given up on: the run's end, or reported and left down.
    fn give_up_on(&mut self, d: Death) -> Result<(), Death> {
        if self.give_up == GiveUp::EndRun || !self.services.iter().any(|s| s.name == d.name) {
            return Err(d);
        }
        let unit = self
            .services
            .iter()
            .find(|s| s.name == d.name)
            .map_or_else(|| d.name.clone(), |s| s.policy.unit.clone());
        self.services.retain(|s| s.name != d.name);
        self.events.push(format!(
            "{unit} failed for good: {}; the other services go on",
            d.what
        ));
        self.failed.push(d);
        Ok(())
    }

    /// The children.
    pub fn children(&mut self) -> &mut Children {
        &mut self.kids
    }

    /// Starts a service under `policy` (its watchdog is the policy's).
    pub fn spawn_service(
        &mut self,
        name: &str,
        exe: &std::path::Path,
        args: &[String],
        env: &[(String, String)],
        policy: Policy,
    ) -> Result<()> {
        let mut limit = StartLimit::default();
        limit.admit(&policy, Instant::now());
        self.kids
            .spawn_with(name, exe, args, env, policy.watchdog)?;
        self.services.retain(|s| s.name != name);
        self.services.push(Service {
            name: name.into(),
            policy,
            limit,
            term_sent: None,
            ending: false,
            restart_due: None,
            down: None,
        });
        Ok(())
    }

    /// `systemctl restart`: SIGTERM now (SIGKILL after `TimeoutStopSec=`),
    /// and a start as soon as it has ended. `false` when `name` is not a
    /// running service.
    pub fn request_restart(&mut self, name: &str) -> bool {
        let Some(s) = self.services.iter_mut().find(|s| s.name == name) else {
            return false;
        };
        if s.term_sent.is_some() || !self.kids.signal(name, Signal::SIGTERM) {
            return false;
        }
        self.kids.continue_if_stopped(name);
        s.term_sent = Some(Instant::now());
        s.ending = true;
        true
    }

    /// Sends `sig` to the running process of `name`. After a SIGTERM or
    /// SIGKILL it counts as down ([`Supervisor::any_down`]) until it is
    /// ready again: its shutdown takes wall time too.
    pub fn signal(&mut self, name: &str, sig: Signal) -> bool {
        let sent = self.kids.signal(name, sig);
        if sent
            && matches!(sig, Signal::SIGTERM | Signal::SIGKILL)
            && let Some(s) = self.services.iter_mut().find(|s| s.name == name)
        {
            s.ending = true;
        }
        sent
    }

    /// Restarts so far, per service (only those restarted).
    pub fn restarts(&self) -> BTreeMap<String, u32> {
        let mut m = BTreeMap::new();
        for r in &self.records {
            *m.entry(r.service.clone()).or_insert(0) += 1;
        }
        m
    }

    /// True while a service is down or starting again, or going down after
    /// a signal the supervisor sent it.
    pub fn any_down(&self) -> bool {
        self.services.iter().any(|s| s.down.is_some() || s.ending)
    }

    /// Every restart so far.
    pub fn records(&self) -> &[RestartRecord] {
        &self.records
    }

    /// Lines to show the operator since the last call (restarts, readiness).
    pub fn take_events(&mut self) -> Vec<String> {
        std::mem::take(&mut self.events)
    }

    /// One supervision step at sim time `sim_s`: reads notifications,
    /// restarts what its policy restarts. `Err` with the death that ends
    /// the run: a child that is not a service, a service its policy does not
    /// restart, or one that hit its start limit.
    pub fn tick(&mut self, sim_s: f64) -> Result<(), Death> {
        self.kids.poll();
        let now = Instant::now();
        for s in &mut self.services {
            if let Some((t, i)) = s.down
                && s.restart_due.is_none()
                && self.kids.get(&s.name).is_some_and(|c| c.ready)
            {
                let r = &mut self.records[i];
                r.ready_at_s = Some(sim_s);
                r.down_wall_s = Some(t.elapsed().as_secs_f64());
                self.events.push(format!(
                    "{} ready again after {:.2} s ({:.2} s sim)",
                    s.name,
                    t.elapsed().as_secs_f64(),
                    sim_s - r.ended_at_s
                ));
                s.down = None;
            }
            if let Some(t) = s.term_sent
                && now.duration_since(t) > s.policy.timeout_stop
            {
                self.kids.signal(&s.name, Signal::SIGKILL);
            }
        }
        while let Some(d) = self.kids.check() {
            let Some(s) = self.services.iter_mut().find(|s| s.name == d.name) else {
                return Err(d);
            };
            let requested = s.term_sent.take().is_some();
            s.ending = false;
            if !requested && !s.policy.restarts_after(d.ending) {
                self.give_up_on(d)?;
                continue;
            }
            if !s.limit.admit(&s.policy, now) {
                let what = format!(
                    "{}; start limit hit ({} starts within {:.0} s): given up, as systemd gives up on {}",
                    d.what,
                    s.policy.start_limit_burst,
                    s.policy.start_limit_interval.as_secs_f64(),
                    s.policy.unit
                );
                self.give_up_on(Death { what, ..d })?;
                continue;
            }
            let wait = if requested {
                Duration::ZERO
            } else {
                s.policy.restart_sec
            };
            s.restart_due = Some(now + wait);
            self.records.push(RestartRecord {
                service: s.name.clone(),
                why: d.what.clone(),
                ended_at_s: sim_s,
                ready_at_s: None,
                down_wall_s: None,
            });
            s.down = Some((now, self.records.len() - 1));
            self.events.push(format!(
                "{} {}; {} in {:.0} ms",
                d.name,
                d.what,
                if requested {
                    "starting again"
                } else {
                    "restarting"
                },
                wait.as_secs_f64() * 1e3
            ));
        }
        let mut unstarted = Vec::new();
        for s in &mut self.services {
            if s.restart_due.is_some_and(|t| now >= t) {
                s.restart_due = None;
                if let Err(e) = self.kids.restart(&s.name, s.policy.timeout_start) {
                    let log = self
                        .kids
                        .get(&s.name)
                        .map(|c| c.log.clone())
                        .unwrap_or_default();
                    unstarted.push(Death {
                        name: s.name.clone(),
                        what: format!("could not be started again: {e:#}"),
                        log,
                        ending: crate::policy::Ending::Timeout,
                    });
                }
            }
        }
        for d in unstarted {
            self.give_up_on(d)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn policy(restart: &str) -> Policy {
        Policy::parse(
            "x.service",
            &format!(
                "[Unit]\nStartLimitIntervalSec=60s\nStartLimitBurst=3\n[Service]\nRestart={restart}\nRestartSec=10ms\n"
            ),
        )
        .unwrap()
    }

    /// Ticks until the supervisor gives up, at most 10 s.
    fn run_until_given_up(sup: &mut Supervisor) -> Death {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(10) {
            if let Err(d) = sup.tick(0.0) {
                return d;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        panic!("still supervising after 10 s: {:?}", sup.records());
    }

    fn supervisor(dir: &Path) -> Supervisor {
        let kids = Children::new(&dir.join("s"), &dir.join("l"), Duration::from_secs(3)).unwrap();
        Supervisor::new(kids)
    }

    /// Run as a child (`UAM_TEST_CHILD=hang`): reports READY=1 on
    /// `NOTIFY_SOCKET`, never pings the watchdog, and sleeps.
    #[test]
    fn child_entry() {
        if std::env::var("UAM_TEST_CHILD").as_deref() != Ok("hang") {
            return;
        }
        let path = std::env::var("NOTIFY_SOCKET").expect("NOTIFY_SOCKET");
        let sock = std::os::unix::net::UnixDatagram::unbound().unwrap();
        sock.send_to(b"READY=1", path).unwrap();
        std::thread::sleep(Duration::from_secs(30));
    }

    #[test]
    fn a_service_that_stops_pinging_its_watchdog_is_aborted_and_restarted() {
        let dir = tempfile::tempdir().unwrap();
        let mut sup = supervisor(dir.path());
        let policy = Policy::parse(
            "x.service",
            "[Unit]\nStartLimitIntervalSec=60s\nStartLimitBurst=5\n[Service]\nRestart=on-failure\nRestartSec=10ms\nWatchdogSec=300ms\n",
        )
        .unwrap();
        let exe = std::env::current_exe().unwrap();
        let args: Vec<String> = [
            "--exact",
            "supervise::tests::child_entry",
            "--nocapture",
            "--test-threads=1",
        ]
        .map(String::from)
        .to_vec();
        sup.spawn_service(
            "x",
            &exe,
            &args,
            &[("UAM_TEST_CHILD".into(), "hang".into())],
            policy,
        )
        .unwrap();
        let start = Instant::now();
        while sup.restarts().get("x").is_none_or(|&n| n < 2)
            && start.elapsed() < Duration::from_secs(20)
        {
            if let Err(d) = sup.tick(0.0) {
                panic!("gave up: {d:?}");
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let r = sup.records();
        assert!(r.len() >= 2, "{r:?}");
        for rec in &r[..2] {
            assert_eq!(
                rec.why, "stopped pinging its watchdog for 0.3 s and was killed (SIGABRT)",
                "{r:?}"
            );
        }
        // The first new process reported READY=1 again before it hung.
        assert!(r[0].ready_at_s.is_some(), "{r:?}");
    }

    #[test]
    fn a_failing_service_is_restarted_until_its_start_limit_then_given_up() {
        let dir = tempfile::tempdir().unwrap();
        let mut sup = supervisor(dir.path());
        sup.spawn_service("x", Path::new("/bin/false"), &[], &[], policy("on-failure"))
            .unwrap();
        let d = run_until_given_up(&mut sup);
        assert!(
            d.what.contains("start limit hit (3 starts within 60 s)"),
            "{}",
            d.what
        );
        // Three starts: the first and two restarts; the fourth is refused.
        assert_eq!(sup.restarts().get("x"), Some(&2));
        assert!(
            sup.records()
                .iter()
                .all(|r| r.why == "exited with status 1")
        );
    }

    #[test]
    fn under_always_a_clean_exit_and_a_sigterm_from_outside_are_restarted_after_restart_sec() {
        let dir = tempfile::tempdir().unwrap();
        let mut sup = supervisor(dir.path());
        sup.spawn_service("x", Path::new("/bin/true"), &[], &[], policy("always"))
            .unwrap();
        let d = run_until_given_up(&mut sup);
        assert!(
            d.what.contains("start limit hit (3 starts within 60 s)"),
            "{}",
            d.what
        );
        assert_eq!(sup.restarts().get("x"), Some(&2));
        assert!(
            sup.records()
                .iter()
                .all(|r| r.why == "exited with status 0")
        );

        // SIGTERM sent to the process, as `kill -TERM` from a shell: not a
        // requested restart, so the policy decides, and `always` restarts.
        let mut sup = supervisor(dir.path());
        sup.spawn_service(
            "y",
            Path::new("/bin/sleep"),
            &["30".into()],
            &[],
            policy("always"),
        )
        .unwrap();
        let pid = sup.children().pid("y").unwrap();
        nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid as i32), Signal::SIGTERM).unwrap();
        let start = Instant::now();
        while sup.children().pid("y").is_none_or(|p| p == pid)
            && start.elapsed() < Duration::from_secs(5)
        {
            sup.tick(0.0).unwrap();
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(sup.restarts().get("y"), Some(&1));
        assert_eq!(sup.records()[0].why, "was killed by signal SIGTERM");
        let again = sup.children().pid("y").expect("started again");
        assert_ne!(again, pid);
    }

    #[test]
    fn keep_others_reports_a_unit_given_up_on_and_supervises_the_rest() {
        let dir = tempfile::tempdir().unwrap();
        let mut sup = supervisor(dir.path()).with_give_up(GiveUp::KeepOthers);
        sup.spawn_service("bad", Path::new("/bin/false"), &[], &[], policy("always"))
            .unwrap();
        sup.spawn_service(
            "good",
            Path::new("/bin/sleep"),
            &["30".into()],
            &[],
            policy("always"),
        )
        .unwrap();
        let good = sup.children().pid("good").unwrap();
        let start = Instant::now();
        let mut events = Vec::new();
        while sup.failed().is_empty() && start.elapsed() < Duration::from_secs(10) {
            sup.tick(0.0)
                .expect("a unit given up on does not end supervision");
            events.extend(sup.take_events());
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(sup.failed().len(), 1, "{events:?}");
        assert_eq!(sup.failed()[0].name, "bad");
        assert!(
            events.iter().any(|e| e
                .starts_with("x.service failed for good: exited with status 1; start limit hit")),
            "{events:?}"
        );
        assert_eq!(sup.supervised(), ["good"]);
        // The other service was never touched, and is still supervised: a
        // kill of it is restarted.
        assert_eq!(sup.children().pid("good"), Some(good));
        assert!(!sup.any_down());
        assert!(sup.signal("good", Signal::SIGKILL));
        // Down from the signal on, before its end is seen: the simulator
        // runs at real time through the shutdown as through the start.
        assert!(sup.any_down());
        let start = Instant::now();
        while !sup.restarts().contains_key("good") && start.elapsed() < Duration::from_secs(5) {
            sup.tick(0.0).unwrap();
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(sup.restarts().get("good"), Some(&1));
        sup.children().stop_all(Duration::from_secs(2));
    }

    #[test]
    fn a_clean_exit_is_not_restarted_on_failure_but_a_requested_restart_is() {
        let dir = tempfile::tempdir().unwrap();
        let mut sup = supervisor(dir.path());
        sup.spawn_service("x", Path::new("/bin/true"), &[], &[], policy("on-failure"))
            .unwrap();
        let d = run_until_given_up(&mut sup);
        assert_eq!(d.what, "exited with status 0");
        assert!(sup.restarts().is_empty());

        // A `systemctl restart` (SIGTERM, exits cleanly) starts it again at once.
        let mut sup = supervisor(dir.path());
        sup.spawn_service(
            "y",
            Path::new("/bin/sleep"),
            &["30".into()],
            &[],
            policy("on-failure"),
        )
        .unwrap();
        assert!(sup.request_restart("y"));
        let start = Instant::now();
        while sup.restarts().is_empty() && start.elapsed() < Duration::from_secs(5) {
            sup.tick(0.0).unwrap();
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(sup.restarts().get("y"), Some(&1));
        assert_eq!(sup.records()[0].why, "was killed by signal SIGTERM");
    }
}
