//! Supervision of the services as their shipped units say ([`Policy`]): a
//! service that ends is restarted after `RestartSec=` when its `Restart=`
//! asks for it, until its start limit is hit; a restart requested by the
//! operator (`systemctl restart`, the `term:` fault) is immediate.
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

struct Service {
    name: String,
    policy: Policy,
    limit: StartLimit,
    /// A requested restart: SIGTERM sent at.
    term_sent: Option<Instant>,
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
}

impl Supervisor {
    /// Supervises `kids`.
    pub fn new(kids: Children) -> Self {
        Supervisor {
            kids,
            services: Vec::new(),
            records: Vec::new(),
            events: Vec::new(),
        }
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
        true
    }

    /// Sends `sig` to the running process of `name`.
    pub fn signal(&mut self, name: &str, sig: Signal) -> bool {
        self.kids.signal(name, sig)
    }

    /// Restarts so far, per service (only those restarted).
    pub fn restarts(&self) -> BTreeMap<String, u32> {
        let mut m = BTreeMap::new();
        for r in &self.records {
            *m.entry(r.service.clone()).or_insert(0) += 1;
        }
        m
    }

    /// True while a service is down or starting again.
    pub fn any_down(&self) -> bool {
        self.services.iter().any(|s| s.down.is_some())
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
            if !requested && !s.policy.restarts_after(d.ending) {
                return Err(d);
            }
            if !s.limit.admit(&s.policy, now) {
                return Err(Death {
                    what: format!(
                        "{}; start limit hit ({} starts within {:.0} s): given up, as systemd gives up on {}",
                        d.what,
                        s.policy.start_limit_burst,
                        s.policy.start_limit_interval.as_secs_f64(),
                        s.policy.unit
                    ),
                    ..d
                });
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
        for s in &mut self.services {
            if s.restart_due.is_some_and(|t| now >= t) {
                s.restart_due = None;
                if let Err(e) = self.kids.restart(&s.name, s.policy.timeout_start) {
                    let log = self
                        .kids
                        .get(&s.name)
                        .map(|c| c.log.clone())
                        .unwrap_or_default();
                    return Err(Death {
                        name: s.name.clone(),
                        what: format!("could not be started again: {e:#}"),
                        log,
                        ending: crate::policy::Ending::Timeout,
                    });
                }
            }
        }
        Ok(())
    }
}
