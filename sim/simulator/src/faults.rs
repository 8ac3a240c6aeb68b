//! The faults the simulator injects (`uam-simulator --fault SPEC`), on its
//! sim clock so that they land at the same sim time at any speed.
//!
//! A [`FaultSchedule`] is built from the specs (process faults are refused:
//! the launcher applies those) and answers, for a sim time, which lasting
//! faults hold ([`FaultSchedule::mocap_tracked`],
//! [`FaultSchedule::servo_silent`], [`FaultSchedule::link_cut`]) and which
//! one-event faults are due ([`FaultSchedule::due`]). Pure: the binary
//! applies the answers to the emulators.

use uam_faults::{Body, Fault, FaultSpec};

/// How long a rebooting servo does not answer before it is back (torque
/// off), s: a brown-out reset and the boot of its firmware.
pub const REBOOT_SILENT_S: f64 = 0.2;

/// Why a fault cannot be injected by the simulator; each names the spec.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FaultError {
    /// A kill, term or stop: the launcher signals the service's process.
    #[error(
        "fault `{0}`: a process fault is applied by the launcher (uam sitl --fault), not by the simulator"
    )]
    ProcessFault(String),
    /// A joint the airframe does not have.
    #[error("fault `{spec}`: the airframe has {joints} joints")]
    NoSuchJoint {
        /// The spec.
        spec: String,
        /// Joints of the airframe.
        joints: usize,
    },
}

/// A fault boundary crossed: what the binary does at that sim time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The fault begins (a one-event fault: it happens).
    Begin(FaultSpec),
    /// A lasting fault ends (a reboot: the servo answers again).
    End(FaultSpec),
}

impl Event {
    /// The fault's spec.
    pub fn spec(&self) -> &FaultSpec {
        match self {
            Event::Begin(s) | Event::End(s) => s,
        }
    }
}

fn ns(s: f64) -> u64 {
    (s.max(0.0) * 1e9).round() as u64
}

/// The faults of one run, in sim time.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultSchedule {
    faults: Vec<Entry>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    spec: FaultSpec,
    begin_ns: u64,
    end_ns: u64,
    begun: bool,
    ended: bool,
}

impl Entry {
    fn holds(&self, now_ns: u64) -> bool {
        (self.begin_ns..self.end_ns).contains(&now_ns)
    }
}

impl FaultSchedule {
    /// The schedule of `specs` on an arm of `joints` joints.
    pub fn new(specs: &[FaultSpec], joints: usize) -> Result<Self, FaultError> {
        let mut faults = Vec::with_capacity(specs.len());
        for spec in specs {
            if spec.is_process_fault() {
                return Err(FaultError::ProcessFault(spec.to_string()));
            }
            if let Fault::ServoSilent { joint, .. } | Fault::ServoReboot { joint } = spec.fault
                && usize::from(joint) > joints
            {
                return Err(FaultError::NoSuchJoint {
                    spec: spec.to_string(),
                    joints,
                });
            }
            let begin_ns = ns(spec.at_s);
            let end_ns = match spec.fault {
                Fault::ServoReboot { .. } => ns(spec.at_s + REBOOT_SILENT_S),
                _ => ns(spec.end_s()),
            };
            faults.push(Entry {
                spec: *spec,
                begin_ns,
                end_ns,
                begun: false,
                ended: false,
            });
        }
        faults.sort_by_key(|e| e.begin_ns);
        Ok(Self { faults })
    }

    /// No faults.
    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// The boundaries crossed up to `now_ns` since the last call, in time
    /// order (each once).
    pub fn due(&mut self, now_ns: u64) -> Vec<Event> {
        let mut out: Vec<(u64, Event)> = Vec::new();
        for e in &mut self.faults {
            if !e.begun && now_ns >= e.begin_ns {
                e.begun = true;
                out.push((e.begin_ns, Event::Begin(e.spec)));
            }
            let lasting = e.end_ns > e.begin_ns;
            if lasting && !e.ended && now_ns >= e.end_ns {
                e.ended = true;
                out.push((e.end_ns, Event::End(e.spec)));
            }
        }
        out.sort_by_key(|(t, _)| *t);
        out.into_iter().map(|(_, e)| e).collect()
    }

    /// Whether mocap tracks `body` at `now_ns` (no dropout of it holds).
    pub fn mocap_tracked(&self, body: Body, now_ns: u64) -> bool {
        !self.faults.iter().any(|e| {
            matches!(e.spec.fault, Fault::MocapDropout { body: b, .. } if b == body)
                && e.holds(now_ns)
        })
    }

    /// Whether joint `joint`'s servo (1-based) is silent at `now_ns`: a
    /// silent fault holds, or it is rebooting.
    pub fn servo_silent(&self, joint: u8, now_ns: u64) -> bool {
        self.faults.iter().any(|e| {
            matches!(e.spec.fault,
                Fault::ServoSilent { joint: j, .. } | Fault::ServoReboot { joint: j } if j == joint)
                && e.holds(now_ns)
        })
    }

    /// Whether the mocap server is away (`mocap-restart`) at `now_ns`.
    pub fn mocap_server_down(&self, now_ns: u64) -> bool {
        self.faults
            .iter()
            .any(|e| matches!(e.spec.fault, Fault::MocapRestart { .. }) && e.holds(now_ns))
    }

    /// Whether the MAVLink link is cut at `now_ns`.
    pub fn link_cut(&self, now_ns: u64) -> bool {
        self.faults
            .iter()
            .any(|e| matches!(e.spec.fault, Fault::MavlinkCut { .. }) && e.holds(now_ns))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn specs(s: &[&str]) -> Vec<FaultSpec> {
        s.iter().map(|s| s.parse().unwrap()).collect()
    }

    #[test]
    fn process_faults_and_missing_joints_are_refused_naming_the_spec() {
        let e = FaultSchedule::new(&specs(&["kill:planner@3"]), 4).unwrap_err();
        assert!(matches!(e, FaultError::ProcessFault(_)));
        assert!(e.to_string().contains("kill:planner@3"), "{e}");
        assert!(e.to_string().contains("launcher"), "{e}");
        let e = FaultSchedule::new(&specs(&["servo-reboot:q6@3"]), 4).unwrap_err();
        assert!(e.to_string().contains("servo-reboot:q6@3"), "{e}");
        assert!(e.to_string().contains("4 joints"), "{e}");
        assert!(
            FaultSchedule::new(&specs(&["servo-silent:q4@1+1"]), 4).is_ok(),
            "q4 of 4 joints"
        );
    }

    #[test]
    fn lasting_faults_hold_from_their_time_for_their_duration() {
        let s = FaultSchedule::new(
            &specs(&[
                "mocap-dropout:body@14+0.5",
                "servo-silent:q2@3+1",
                "mavlink-cut@5+2",
            ]),
            4,
        )
        .unwrap();
        assert!(s.mocap_tracked(Body::Body, 13_999 * MS));
        assert!(!s.mocap_tracked(Body::Body, 14_000 * MS));
        assert!(!s.mocap_tracked(Body::Body, 14_499 * MS));
        assert!(s.mocap_tracked(Body::Body, 14_500 * MS));
        assert!(s.mocap_tracked(Body::Target, 14_200 * MS), "the other body");
        assert!(s.servo_silent(2, 3_500 * MS) && !s.servo_silent(2, 4_000 * MS));
        assert!(!s.servo_silent(3, 3_500 * MS), "the other joints answer");
        assert!(!s.link_cut(4_999 * MS) && s.link_cut(5_000 * MS) && s.link_cut(6_999 * MS));
        assert!(!s.link_cut(7_000 * MS));
    }

    #[test]
    fn overlapping_dropouts_hold_until_the_last_ends() {
        let s = FaultSchedule::new(
            &specs(&["mocap-dropout:target@1+1", "mocap-dropout:target@1.5+1"]),
            4,
        )
        .unwrap();
        assert!(!s.mocap_tracked(Body::Target, 2_200 * MS));
        assert!(s.mocap_tracked(Body::Target, 2_500 * MS));
    }

    #[test]
    fn a_reboot_silences_its_servo_briefly_and_ends_once() {
        let mut s = FaultSchedule::new(&specs(&["servo-reboot:q3@2"]), 4).unwrap();
        assert!(s.due(1_999 * MS).is_empty());
        let due = s.due(2_000 * MS);
        assert!(
            matches!(due.as_slice(), [Event::Begin(f)] if f.fault == Fault::ServoReboot { joint: 3 })
        );
        assert!(s.servo_silent(3, 2_100 * MS));
        let end = ns(2.0 + REBOOT_SILENT_S);
        assert!(!s.servo_silent(3, end));
        assert!(matches!(s.due(end).as_slice(), [Event::End(_)]));
        assert!(s.due(10_000 * MS).is_empty(), "each boundary once");
    }

    #[test]
    fn events_come_in_time_order_even_when_a_step_crosses_several() {
        let mut s = FaultSchedule::new(
            &specs(&[
                "pilot-offboard@2",
                "pilot-override@1",
                "mavlink-cut@0.5+0.6",
                "autopilot-failsafe@1.05",
            ]),
            4,
        )
        .unwrap();
        let got: Vec<String> = s
            .due(3_000 * MS)
            .iter()
            .map(|e| match e {
                Event::Begin(f) => format!("begin {f}"),
                Event::End(f) => format!("end {f}"),
            })
            .collect();
        assert_eq!(
            got,
            [
                "begin mavlink-cut@0.5+0.6",
                "begin pilot-override@1",
                "begin autopilot-failsafe@1.05",
                "end mavlink-cut@0.5+0.6",
                "begin pilot-offboard@2",
            ]
        );
    }
}
