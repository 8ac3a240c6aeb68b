//! Fault specifications for SITL runs (`uam sitl --fault SPEC`).
//!
//! # Grammar
//! A spec names a fault, what it hits, and a sim time `T` in seconds; faults
//! that last take a duration `D`:
//!
//! | spec | fault | applied by |
//! |---|---|---|
//! | `kill:SERVICE@T` | SIGKILL | the launcher |
//! | `term:SERVICE@T` | SIGTERM, as an external `kill -TERM`: the service exits cleanly and its unit's `Restart=always` starts it again after `RestartSec=` | the launcher |
//! | `restart:SERVICE@T` | a `systemctl restart`: SIGTERM, then started again at once | the launcher |
//! | `stop:SERVICE@T+D` | SIGSTOP for D s, then SIGCONT | the launcher |
//! | `mocap-dropout:body\|target@T+D` | the mocap frames say untracked | the simulator |
//! | `servo-silent:JOINT@T+D` | the joint's servo does not answer | the simulator |
//! | `servo-reboot:JOINT@T` | the joint's servo reboots (torque off) | the simulator |
//! | `mocap-restart@T+D` | the mocap server goes away for D s and comes back on its port | the simulator |
//! | `mavlink-cut@T+D` | no datagram either way | the simulator |
//! | `pilot-override@T` | the pilot switches to POSCTL | the simulator |
//! | `pilot-offboard@T` | the pilot switches back to OFFBOARD | the simulator |
//! | `autopilot-failsafe@T` | PX4 leaves OFFBOARD for Hold | the simulator |
//!
//! `SERVICE` is `estimator`, `planner`, `arm-driver` or `mavlink-bridge`
//! (a `uam-` prefix is accepted); `JOINT` is `q1` … `q8` (or `1` … `8`).
//!
//! ```
//! use uam_faults::{Fault, FaultSpec, Service};
//! let f: FaultSpec = "stop:mavlink-bridge@14+2".parse().unwrap();
//! assert_eq!(f.fault, Fault::Stop { service: Service::MavlinkBridge, duration_s: 2.0 });
//! assert_eq!(f.at_s, 14.0);
//! assert_eq!(f.to_string(), "stop:mavlink-bridge@14+2");
//! ```

use std::fmt;
use std::str::FromStr;

/// A stack service a process fault can hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Service {
    /// `uam-estimator`.
    Estimator,
    /// `uam-planner`.
    Planner,
    /// `uam-arm-driver`.
    ArmDriver,
    /// `uam-mavlink-bridge`.
    MavlinkBridge,
}

impl Service {
    /// Every service, in start order.
    pub const ALL: [Service; 4] = [
        Service::Estimator,
        Service::Planner,
        Service::ArmDriver,
        Service::MavlinkBridge,
    ];

    /// The short name (`arm-driver`).
    pub fn name(self) -> &'static str {
        match self {
            Service::Estimator => "estimator",
            Service::Planner => "planner",
            Service::ArmDriver => "arm-driver",
            Service::MavlinkBridge => "mavlink-bridge",
        }
    }

    /// The process and unit name (`uam-arm-driver`).
    pub fn process(self) -> &'static str {
        match self {
            Service::Estimator => "uam-estimator",
            Service::Planner => "uam-planner",
            Service::ArmDriver => "uam-arm-driver",
            Service::MavlinkBridge => "uam-mavlink-bridge",
        }
    }

    /// The service named `s` (short or process name).
    pub fn from_name(s: &str) -> Option<Service> {
        let s = s.strip_prefix("uam-").unwrap_or(s);
        Service::ALL.into_iter().find(|v| v.name() == s)
    }
}

impl fmt::Display for Service {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Which mocap rigid body a dropout hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Body {
    /// The vehicle.
    Body,
    /// The object to grasp.
    Target,
}

impl Body {
    /// `body` or `target`.
    pub fn name(self) -> &'static str {
        match self {
            Body::Body => "body",
            Body::Target => "target",
        }
    }
}

/// What a fault does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// SIGKILL to the service.
    Kill {
        /// The service.
        service: Service,
    },
    /// SIGTERM to the service from outside its supervisor (`kill -TERM`):
    /// what happens next is its unit's policy (`Restart=always`: started
    /// again after `RestartSec=`).
    Term {
        /// The service.
        service: Service,
    },
    /// `systemctl restart` of the service: SIGTERM, then started again as
    /// soon as it has ended.
    Restart {
        /// The service.
        service: Service,
    },
    /// SIGSTOP to the service for `duration_s`, then SIGCONT.
    Stop {
        /// The service.
        service: Service,
        /// How long it stays stopped, s.
        duration_s: f64,
    },
    /// The mocap frames of `body` say untracked for `duration_s`.
    MocapDropout {
        /// The rigid body.
        body: Body,
        /// How long, s.
        duration_s: f64,
    },
    /// The servo of joint `joint` (1-based) does not answer for `duration_s`.
    ServoSilent {
        /// Joint number, 1-based (`q2` is 2).
        joint: u8,
        /// How long, s.
        duration_s: f64,
    },
    /// The servo of joint `joint` (1-based) reboots: it comes back with torque off.
    ServoReboot {
        /// Joint number, 1-based.
        joint: u8,
    },
    /// The mocap server (`uam sitl --mocap vrpn|natnet`) goes away for
    /// `duration_s`, then comes back on the same port: its clients lose
    /// their connection and must connect again. With `--mocap direct` no
    /// mocap frame is published for that long.
    MocapRestart {
        /// How long the server is away, s.
        duration_s: f64,
    },
    /// No MAVLink datagram goes either way for `duration_s`.
    MavlinkCut {
        /// How long, s.
        duration_s: f64,
    },
    /// The pilot switches the autopilot to POSCTL.
    PilotOverride,
    /// The pilot switches the autopilot back to OFFBOARD.
    PilotOffboard,
    /// The autopilot leaves OFFBOARD for Hold on its own (a failsafe).
    AutopilotFailsafe,
}

/// Largest joint number a spec may name.
pub const MAX_JOINT: u8 = 8;

impl Fault {
    /// The spec's keyword (`kill`, `mocap-dropout`, …).
    pub fn keyword(&self) -> &'static str {
        match self {
            Fault::Kill { .. } => "kill",
            Fault::Term { .. } => "term",
            Fault::Restart { .. } => "restart",
            Fault::Stop { .. } => "stop",
            Fault::MocapDropout { .. } => "mocap-dropout",
            Fault::ServoSilent { .. } => "servo-silent",
            Fault::ServoReboot { .. } => "servo-reboot",
            Fault::MocapRestart { .. } => "mocap-restart",
            Fault::MavlinkCut { .. } => "mavlink-cut",
            Fault::PilotOverride => "pilot-override",
            Fault::PilotOffboard => "pilot-offboard",
            Fault::AutopilotFailsafe => "autopilot-failsafe",
        }
    }

    /// The service a process fault hits (applied by the launcher); `None`
    /// for faults of the plant, the links and the pilot (applied by the
    /// simulator).
    pub fn service(&self) -> Option<Service> {
        match *self {
            Fault::Kill { service }
            | Fault::Term { service }
            | Fault::Restart { service }
            | Fault::Stop { service, .. } => Some(service),
            _ => None,
        }
    }

    /// How long the fault lasts, s (`None`: it is one event).
    pub fn duration_s(&self) -> Option<f64> {
        match *self {
            Fault::Stop { duration_s, .. }
            | Fault::MocapDropout { duration_s, .. }
            | Fault::ServoSilent { duration_s, .. }
            | Fault::MocapRestart { duration_s }
            | Fault::MavlinkCut { duration_s } => Some(duration_s),
            _ => None,
        }
    }
}

/// A fault and the sim time it is injected at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    /// What breaks.
    pub fault: Fault,
    /// Sim time of the injection, s.
    pub at_s: f64,
}

impl FaultSpec {
    /// Sim time the fault ends, s (the injection time for one-event faults).
    pub fn end_s(&self) -> f64 {
        self.at_s + self.fault.duration_s().unwrap_or(0.0)
    }

    /// True for a fault the launcher applies (it hits a service's process).
    pub fn is_process_fault(&self) -> bool {
        self.fault.service().is_some()
    }
}

/// Why a fault spec was refused; each names the spec.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FaultSpecError {
    /// No `@T`.
    #[error("fault `{0}`: no time (write KIND[:WHAT]@T, e.g. kill:planner@14)")]
    NoTime(String),
    /// An unknown fault keyword.
    #[error(
        "fault `{spec}`: unknown kind `{kind}` (kill, term, restart, stop, mocap-dropout, mocap-restart, servo-silent, servo-reboot, mavlink-cut, pilot-override, pilot-offboard, autopilot-failsafe)"
    )]
    UnknownKind {
        /// The spec.
        spec: String,
        /// The keyword read.
        kind: String,
    },
    /// A service, body or joint that is missing or unknown.
    #[error("fault `{spec}`: {what}")]
    BadTarget {
        /// The spec.
        spec: String,
        /// What is wrong.
        what: String,
    },
    /// A time or duration that is not a finite number ≥ 0 (> 0 for a duration).
    #[error("fault `{spec}`: {what}")]
    BadTime {
        /// The spec.
        spec: String,
        /// What is wrong.
        what: String,
    },
    /// A duration given to a one-event fault, or none to a lasting one.
    #[error("fault `{spec}`: {what}")]
    Duration {
        /// The spec.
        spec: String,
        /// What is wrong.
        what: String,
    },
}

/// What a run offers its faults: checked by [`FaultSpec::check`] before
/// anything starts.
#[derive(Debug, Clone, PartialEq)]
pub struct RunShape<'a> {
    /// The airframe's name, for the message.
    pub airframe: &'a str,
    /// The arm's joints (`q1` … `qN`).
    pub joints: usize,
    /// The scenario's name, for the message.
    pub scenario: &'a str,
    /// The scenario's sim duration, s.
    pub duration_s: f64,
}

/// Why a fault spec does not fit the run it was given to.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--fault {spec}: {what}")]
pub struct UnfitFault {
    /// The spec.
    pub spec: String,
    /// What is wrong.
    pub what: String,
}

impl FaultSpec {
    /// Checks the spec against the run's airframe and scenario: a joint the
    /// arm has, and an end within the scenario. (A service is one that every
    /// run starts: parsing refuses any other.) The error names the spec and
    /// what does not fit.
    pub fn check(&self, run: &RunShape<'_>) -> Result<(), UnfitFault> {
        let unfit = |what: String| UnfitFault {
            spec: self.to_string(),
            what,
        };
        match self.fault {
            Fault::ServoSilent { joint, .. } | Fault::ServoReboot { joint }
                if joint as usize > run.joints =>
            {
                return Err(unfit(format!(
                    "the airframe `{}` has no joint q{joint}: its arm has {} joints (q1 … q{})",
                    run.airframe, run.joints, run.joints
                )));
            }
            _ => {}
        }
        if !(run.duration_s.is_finite() && self.end_s() <= run.duration_s) {
            return Err(unfit(format!(
                "ends at {:.1} s, after the scenario `{}` ends ({:.1} s)",
                self.end_s(),
                run.scenario,
                run.duration_s
            )));
        }
        Ok(())
    }
}

fn number(spec: &str, what: &str, s: &str, positive: bool) -> Result<f64, FaultSpecError> {
    let v: f64 = s.trim().parse().map_err(|_| FaultSpecError::BadTime {
        spec: spec.into(),
        what: format!("{what} `{s}` is not a number of seconds"),
    })?;
    if !v.is_finite() || v < 0.0 || (positive && v == 0.0) {
        return Err(FaultSpecError::BadTime {
            spec: spec.into(),
            what: format!(
                "{what} {v} must be {}",
                if positive { "> 0" } else { "≥ 0" }
            ),
        });
    }
    Ok(v)
}

impl FromStr for FaultSpec {
    type Err = FaultSpecError;

    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let s = spec.trim();
        let (head, time) = s
            .rsplit_once('@')
            .ok_or_else(|| FaultSpecError::NoTime(s.into()))?;
        let (at, dur) = match time.split_once('+') {
            Some((a, d)) => (a, Some(number(s, "duration", d, true)?)),
            None => (time, None),
        };
        let at_s = number(s, "time", at, false)?;
        let (kind, what) = match head.split_once(':') {
            Some((k, w)) => (k, Some(w)),
            None => (head, None),
        };
        let bad = |what: String| FaultSpecError::BadTarget {
            spec: s.into(),
            what,
        };
        let service = || -> Result<Service, FaultSpecError> {
            let w = what.ok_or_else(|| {
                bad(format!(
                    "`{kind}` needs a service: {kind}:planner@T (estimator, planner, arm-driver, mavlink-bridge)"
                ))
            })?;
            Service::from_name(w).ok_or_else(|| {
                bad(format!(
                    "unknown service `{w}` (estimator, planner, arm-driver, mavlink-bridge)"
                ))
            })
        };
        let joint = || -> Result<u8, FaultSpecError> {
            let w = what.ok_or_else(|| bad(format!("`{kind}` needs a joint: {kind}:q2@T")))?;
            let n = w.strip_prefix('q').unwrap_or(w);
            match n.parse::<u8>() {
                Ok(j) if (1..=MAX_JOINT).contains(&j) => Ok(j),
                _ => Err(bad(format!(
                    "unknown joint `{w}` (q1 … q{MAX_JOINT}, 1-based)"
                ))),
            }
        };
        let no_target = || match what {
            Some(w) => Err(bad(format!("`{kind}` takes no target, got `{w}`"))),
            None => Ok(()),
        };
        let lasting = || {
            dur.ok_or_else(|| FaultSpecError::Duration {
                spec: s.into(),
                what: format!("`{kind}` lasts: give a duration, {kind}…@T+D"),
            })
        };
        let event = || match dur {
            Some(_) => Err(FaultSpecError::Duration {
                spec: s.into(),
                what: format!("`{kind}` is one event: no +D"),
            }),
            None => Ok(()),
        };
        let fault = match kind {
            "kill" => {
                event()?;
                Fault::Kill {
                    service: service()?,
                }
            }
            "term" => {
                event()?;
                Fault::Term {
                    service: service()?,
                }
            }
            "restart" => {
                event()?;
                Fault::Restart {
                    service: service()?,
                }
            }
            "stop" => Fault::Stop {
                service: service()?,
                duration_s: lasting()?,
            },
            "mocap-dropout" => {
                let body = match what {
                    Some("body") => Body::Body,
                    Some("target") => Body::Target,
                    Some(w) => return Err(bad(format!("unknown rigid body `{w}` (body, target)"))),
                    None => return Err(bad("`mocap-dropout` needs body or target".into())),
                };
                Fault::MocapDropout {
                    body,
                    duration_s: lasting()?,
                }
            }
            "servo-silent" => Fault::ServoSilent {
                joint: joint()?,
                duration_s: lasting()?,
            },
            "servo-reboot" => {
                event()?;
                Fault::ServoReboot { joint: joint()? }
            }
            "mavlink-cut" => {
                no_target()?;
                Fault::MavlinkCut {
                    duration_s: lasting()?,
                }
            }
            "mocap-restart" => {
                no_target()?;
                Fault::MocapRestart {
                    duration_s: lasting()?,
                }
            }
            "pilot-override" | "pilot-offboard" | "autopilot-failsafe" => {
                no_target()?;
                event()?;
                match kind {
                    "pilot-override" => Fault::PilotOverride,
                    "pilot-offboard" => Fault::PilotOffboard,
                    _ => Fault::AutopilotFailsafe,
                }
            }
            k => {
                return Err(FaultSpecError::UnknownKind {
                    spec: s.into(),
                    kind: k.into(),
                });
            }
        };
        Ok(FaultSpec { fault, at_s })
    }
}

impl fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.fault.keyword())?;
        match self.fault {
            Fault::Kill { service }
            | Fault::Term { service }
            | Fault::Restart { service }
            | Fault::Stop { service, .. } => write!(f, ":{service}")?,
            Fault::MocapDropout { body, .. } => write!(f, ":{}", body.name())?,
            Fault::ServoSilent { joint, .. } | Fault::ServoReboot { joint } => {
                write!(f, ":q{joint}")?
            }
            _ => {}
        }
        write!(f, "@{}", self.at_s)?;
        if let Some(d) = self.fault.duration_s() {
            write!(f, "+{d}")?;
        }
        Ok(())
    }
}

impl serde::Serialize for FaultSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for FaultSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_parses_and_prints_back_the_same() {
        for s in [
            "kill:planner@14",
            "term:arm-driver@14.5",
            "restart:planner@14",
            "stop:mavlink-bridge@14+2",
            "mocap-dropout:body@14+0.5",
            "mocap-dropout:target@3+1",
            "servo-silent:q2@14+1",
            "servo-reboot:q3@14",
            "mavlink-cut@14+3",
            "mocap-restart@14+0.3",
            "pilot-override@14",
            "pilot-offboard@20",
            "autopilot-failsafe@14",
        ] {
            let f: FaultSpec = s.parse().unwrap_or_else(|e| panic!("{s}: {e}"));
            assert_eq!(f.to_string(), s);
            let j = serde_json::to_string(&f).unwrap();
            assert_eq!(serde_json::from_str::<FaultSpec>(&j).unwrap(), f);
        }
    }

    #[test]
    fn process_names_and_numeric_joints_are_accepted() {
        let f: FaultSpec = "kill:uam-estimator@1".parse().unwrap();
        assert_eq!(
            f.fault,
            Fault::Kill {
                service: Service::Estimator
            }
        );
        assert!(f.is_process_fault());
        let f: FaultSpec = "servo-silent:4@2+1".parse().unwrap();
        assert_eq!(
            f.fault,
            Fault::ServoSilent {
                joint: 4,
                duration_s: 1.0
            }
        );
        assert!(!f.is_process_fault());
        assert_eq!(f.end_s(), 3.0);
    }

    #[test]
    fn specs_that_do_not_fit_the_airframe_or_scenario_are_refused_by_name() {
        let run = RunShape {
            airframe: "paper-uam",
            joints: 4,
            scenario: "grasp-moving-target",
            duration_s: 32.0,
        };
        for ok in [
            "servo-silent:q4@14+1",
            "kill:planner@32",
            "stop:arm-driver@14+18",
        ] {
            let f: FaultSpec = ok.parse().unwrap();
            assert_eq!(f.check(&run), Ok(()), "{ok}");
        }
        for (s, needle) in [
            (
                "servo-silent:q6@14+1",
                "the airframe `paper-uam` has no joint q6: its arm has 4 joints (q1 … q4)",
            ),
            ("servo-reboot:q5@14", "no joint q5"),
            (
                "stop:planner@30+3",
                "ends at 33.0 s, after the scenario `grasp-moving-target` ends (32.0 s)",
            ),
            ("kill:planner@40", "after the scenario"),
        ] {
            let f: FaultSpec = s.parse().unwrap();
            let e = f.check(&run).unwrap_err().to_string();
            assert!(e.starts_with(&format!("--fault {s}: ")), "{e}");
            assert!(e.contains(needle), "{s}: {e}");
        }
    }

    #[test]
    fn bad_specs_are_refused_naming_what_is_wrong() {
        for (s, needle) in [
            ("kill:planner", "no time"),
            ("explode:planner@3", "unknown kind `explode`"),
            ("kill:navigator@3", "unknown service `navigator`"),
            ("kill@3", "needs a service"),
            ("kill:planner@3+1", "one event"),
            ("stop:planner@3", "give a duration"),
            ("stop:planner@3+0", "must be > 0"),
            ("kill:planner@-1", "must be ≥ 0"),
            ("kill:planner@soon", "not a number"),
            ("servo-silent:q9@3+1", "unknown joint `q9`"),
            ("mocap-dropout:arm@3+1", "unknown rigid body `arm`"),
            ("mavlink-cut:link@3+1", "takes no target"),
            ("pilot-override@3+1", "one event"),
        ] {
            let e = s.parse::<FaultSpec>().unwrap_err().to_string();
            assert!(e.contains(needle), "{s}: {e}");
            assert!(e.contains(s.trim()), "{s}: the error names the spec: {e}");
        }
    }
}
