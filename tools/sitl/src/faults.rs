//! The process faults of a run (`kill:`, `term:`, `restart:`, `stop:`),
//! applied by the launcher at their sim times; the other faults go to the
//! simulator.

use uam_faults::{Fault, FaultSpec, Service};
use uam_record::Injection;

/// What the launcher does to a service's process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// SIGKILL.
    Kill(Service),
    /// SIGTERM as an external `kill -TERM` sends it: the supervisor sees a
    /// clean exit and applies the unit's policy.
    Term(Service),
    /// SIGTERM, then started again at once (`systemctl restart`).
    Restart(Service),
    /// SIGSTOP.
    Stop(Service),
    /// SIGCONT (the end of a `stop:` fault).
    Continue(Service),
}

#[derive(Debug, Clone)]
struct Item {
    spec: FaultSpec,
    applied_at_s: Option<f64>,
    continued: bool,
}

/// The faults of a run, in the order of their times.
#[derive(Debug, Clone, Default)]
pub struct Schedule {
    items: Vec<Item>,
}

impl Schedule {
    /// The schedule of `specs` (any order).
    pub fn new(specs: &[FaultSpec]) -> Self {
        let mut items: Vec<Item> = specs
            .iter()
            .map(|&spec| Item {
                spec,
                applied_at_s: None,
                continued: false,
            })
            .collect();
        items.sort_by(|a, b| a.spec.at_s.total_cmp(&b.spec.at_s));
        Schedule { items }
    }

    /// The faults the simulator applies (everything but process faults).
    pub fn simulator_faults(&self) -> Vec<FaultSpec> {
        self.items
            .iter()
            .map(|i| i.spec)
            .filter(|s| !s.is_process_fault())
            .collect()
    }

    /// The actions due at sim time `sim_s`, each returned once. The
    /// simulator's faults are marked applied when their time is reached
    /// (the simulator applies them on its own clock).
    pub fn due(&mut self, sim_s: f64) -> Vec<Action> {
        let mut out = Vec::new();
        for it in &mut self.items {
            if it.applied_at_s.is_none() && sim_s >= it.spec.at_s {
                it.applied_at_s = Some(if it.spec.is_process_fault() {
                    sim_s
                } else {
                    it.spec.at_s
                });
                match it.spec.fault {
                    Fault::Kill { service } => out.push(Action::Kill(service)),
                    Fault::Term { service } => out.push(Action::Term(service)),
                    Fault::Restart { service } => out.push(Action::Restart(service)),
                    Fault::Stop { service, .. } => out.push(Action::Stop(service)),
                    _ => {}
                }
            }
            if let Fault::Stop { service, .. } = it.spec.fault
                && it.applied_at_s.is_some()
                && !it.continued
                && sim_s >= it.spec.end_s()
            {
                it.continued = true;
                out.push(Action::Continue(service));
            }
        }
        out
    }

    /// The injections, for `run.json`.
    pub fn injections(&self) -> Vec<Injection> {
        self.items
            .iter()
            .map(|i| Injection {
                spec: i.spec,
                injected_at_s: i.applied_at_s,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn specs(s: &[&str]) -> Vec<FaultSpec> {
        s.iter().map(|s| s.parse().unwrap()).collect()
    }

    #[test]
    fn each_action_comes_once_at_its_time_and_a_stop_is_continued_at_its_end() {
        let mut s = Schedule::new(&specs(&[
            "stop:mavlink-bridge@14+2",
            "kill:planner@3",
            "mocap-dropout:body@5+0.5",
            "term:estimator@3",
            "restart:arm-driver@3",
        ]));
        assert_eq!(s.due(2.9), vec![]);
        assert_eq!(
            s.due(3.02),
            vec![
                Action::Kill(Service::Planner),
                Action::Term(Service::Estimator),
                Action::Restart(Service::ArmDriver)
            ]
        );
        assert_eq!(s.due(3.5), vec![]);
        assert_eq!(s.due(14.0), vec![Action::Stop(Service::MavlinkBridge)]);
        assert_eq!(s.due(15.9), vec![]);
        assert_eq!(s.due(16.01), vec![Action::Continue(Service::MavlinkBridge)]);
        assert_eq!(s.due(17.0), vec![]);
        let inj = s.injections();
        assert_eq!(inj[0].injected_at_s, Some(3.02));
        assert_eq!(inj[3].spec.to_string(), "mocap-dropout:body@5+0.5");
        assert_eq!(inj[3].injected_at_s, Some(5.0));
        assert_eq!(s.simulator_faults(), specs(&["mocap-dropout:body@5+0.5"]));
    }

    #[test]
    fn a_fault_after_the_run_ended_was_never_injected() {
        let mut s = Schedule::new(&specs(&["kill:planner@30"]));
        s.due(20.0);
        assert_eq!(s.injections()[0].injected_at_s, None);
    }
}
