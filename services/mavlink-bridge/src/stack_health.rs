//! The health of the companion's stack as the ground station sees it: the
//! bridge's MAVLink HEARTBEAT says `MAV_STATE_CRITICAL` while a watched
//! service is down (its `health/<service>` silent past the timeout, or
//! stopping) or in Error, and a STATUSTEXT goes out on each change.
//!
//! Times are the monotonic clock (health is published on it, also in SITL).

use uam_mavlink_link::mavlink::dialects::common::{MavSeverity, MavState};
use uam_msgs::ServiceState;

#[derive(Debug, Clone)]
struct Watched {
    name: String,
    last: Option<(u64, ServiceState)>,
}

/// What is wrong with one service.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Problem {
    /// No health for longer than the timeout (or it is stopping).
    Down(String),
    /// It reports Error.
    Error(String),
}

/// The watched services and their last health.
#[derive(Debug, Clone)]
pub struct StackHealth {
    services: Vec<Watched>,
    timeout_ns: u64,
    start_ns: u64,
    reported: Option<Vec<Problem>>,
}

impl StackHealth {
    /// Watches `services` (names as in `health/<service>`) from `start_ns`;
    /// one silent for `timeout_ns` is down (also one never heard of).
    pub fn new(services: &[String], timeout_ns: u64, start_ns: u64) -> Self {
        Self {
            services: services
                .iter()
                .map(|n| Watched {
                    name: n.clone(),
                    last: None,
                })
                .collect(),
            timeout_ns,
            start_ns,
            reported: None,
        }
    }

    /// The watched names, in order (index for [`StackHealth::on_health`]).
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.services.iter().map(|s| s.name.as_str())
    }

    /// A health message of service `index` received at `now_ns`.
    pub fn on_health(&mut self, index: usize, now_ns: u64, state: ServiceState) {
        if let Some(s) = self.services.get_mut(index) {
            s.last = Some((now_ns, state));
        }
    }

    /// What is wrong at `now_ns`, in service order.
    pub fn problems(&self, now_ns: u64) -> Vec<Problem> {
        self.services
            .iter()
            .filter_map(|s| {
                let since = s.last.map_or(self.start_ns, |(t, _)| t);
                let silent = now_ns.saturating_sub(since) > self.timeout_ns;
                match s.last {
                    _ if silent => Some(Problem::Down(s.name.clone())),
                    Some((_, ServiceState::Stopping)) => Some(Problem::Down(s.name.clone())),
                    Some((_, ServiceState::Error)) => Some(Problem::Error(s.name.clone())),
                    _ => None,
                }
            })
            .collect()
    }

    /// The companion's HEARTBEAT `system_status`: CRITICAL with a problem,
    /// ACTIVE otherwise.
    pub fn system_status(&self, now_ns: u64) -> MavState {
        if self.problems(now_ns).is_empty() {
            MavState::MAV_STATE_ACTIVE
        } else {
            MavState::MAV_STATE_CRITICAL
        }
    }

    /// The STATUSTEXT to send when the stack's health changed since the last
    /// report (the first call reports too): severity and text.
    pub fn change(&mut self, now_ns: u64) -> Option<(MavSeverity, String)> {
        let p = self.problems(now_ns);
        if self.reported.as_ref() == Some(&p) {
            return None;
        }
        let text = if p.is_empty() {
            (MavSeverity::MAV_SEVERITY_INFO, "uam stack ok".to_string())
        } else {
            let parts: Vec<String> = p
                .iter()
                .map(|x| match x {
                    Problem::Down(n) => format!("{n} down"),
                    Problem::Error(n) => format!("{n} error"),
                })
                .collect();
            (
                MavSeverity::MAV_SEVERITY_CRITICAL,
                format!("uam: {}", parts.join(", ")),
            )
        };
        self.reported = Some(p);
        Some(text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn silent_or_error_services_make_the_stack_critical_and_each_change_is_told() {
        let names = ["estimator", "planner"].map(String::from);
        let mut h = StackHealth::new(&names, 1_000 * MS, 0);
        // Just started: nobody heard of yet, but within the timeout.
        assert_eq!(h.system_status(500 * MS), MavState::MAV_STATE_ACTIVE);
        assert_eq!(
            h.change(500 * MS),
            Some((MavSeverity::MAV_SEVERITY_INFO, "uam stack ok".into()))
        );
        h.on_health(0, 900 * MS, ServiceState::Ok);
        // The planner never came up.
        assert_eq!(h.system_status(1_001 * MS), MavState::MAV_STATE_CRITICAL);
        assert_eq!(
            h.change(1_001 * MS),
            Some((
                MavSeverity::MAV_SEVERITY_CRITICAL,
                "uam: planner down".into()
            ))
        );
        assert_eq!(h.change(1_100 * MS), None, "told once");
        h.on_health(1, 1_200 * MS, ServiceState::Ok);
        h.on_health(0, 1_200 * MS, ServiceState::Error);
        assert_eq!(h.change(1_200 * MS).unwrap().1, "uam: estimator error");
        h.on_health(0, 1_300 * MS, ServiceState::Degraded);
        assert_eq!(h.system_status(1_300 * MS), MavState::MAV_STATE_ACTIVE);
        assert_eq!(h.change(1_300 * MS).unwrap().1, "uam stack ok");
        h.on_health(1, 1_400 * MS, ServiceState::Stopping);
        assert_eq!(h.change(1_400 * MS).unwrap().1, "uam: planner down");
        // Silence past the timeout after being up.
        h.on_health(1, 1_500 * MS, ServiceState::Ok);
        h.on_health(0, 1_500 * MS, ServiceState::Ok);
        assert_eq!(h.problems(2_400 * MS), []);
        assert_eq!(
            h.problems(2_501 * MS),
            [
                Problem::Down("estimator".into()),
                Problem::Down("planner".into())
            ]
        );
    }
}
