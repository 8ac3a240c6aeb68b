//! The scenario's pilot: when the RC arm and mode switches move.
//!
//! The companion never arms or takes OFFBOARD on its own; in SITL the
//! scenario's `[sim.pilot]` does, through the emulated autopilot, as an RC switch
//! would (PX4 applies its usual checks, so OFFBOARD is refused until the
//! companion streams setpoints). Each switch moves once: a refused switch is
//! tried again every `retry_s` until PX4 takes it, and never again after that
//! (a PX4 failsafe that leaves OFFBOARD later is not undone by the pilot).
//!
//! Injected faults add switches while the sim runs ([`PilotScript::switch`]):
//! `pilot-override` a takeover to POSCTL, `pilot-offboard` a switch back to
//! OFFBOARD, tried again like the scripted one while PX4 refuses. An OFFBOARD
//! switch still being tried is given up once a later takeover comes.

use uam_config::scenario::Pilot;
use uam_mavlink_link::Px4Mode;
use uam_px4_emu::PilotAction;

/// One switch of the script.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Switch {
    at_ns: u64,
    action: PilotAction,
    /// When it was last tried, ns.
    tried_ns: Option<u64>,
    done: bool,
}

/// The pilot's script, stepped with the sim time and the autopilot's state.
#[derive(Debug, Clone, PartialEq)]
pub struct PilotScript {
    switches: Vec<Switch>,
    retry_ns: u64,
}

fn ns(s: f64) -> u64 {
    (s.max(0.0) * 1e9).round() as u64
}

impl PilotScript {
    /// The script of a scenario's `[sim.pilot]`: arm, OFFBOARD, then the
    /// optional takeover (POSCTL).
    pub fn new(p: &Pilot) -> Self {
        let sw = |at_s: f64, action| Switch {
            at_ns: ns(at_s),
            action,
            tried_ns: None,
            done: false,
        };
        let mut switches = vec![
            sw(p.arm_at_s, PilotAction::Arm),
            sw(p.offboard_at_s, PilotAction::SetMode(Px4Mode::Offboard)),
        ];
        if let Some(t) = p.takeover_at_s {
            switches.push(sw(t, PilotAction::SetMode(Px4Mode::Position)));
        }
        Self {
            switches,
            retry_ns: ns(p.retry_s).max(1),
        }
    }

    /// Adds a switch of `action` at sim time `at_ns` (an injected fault:
    /// the pilot takes over, or gives OFFBOARD back), moved at the next
    /// [`PilotScript::due`] and tried again like the scripted ones.
    pub fn switch(&mut self, at_ns: u64, action: PilotAction) {
        self.switches.push(Switch {
            at_ns,
            action,
            tried_ns: None,
            done: false,
        });
    }

    /// The switches to move at sim time `now_ns`, given what the autopilot
    /// reports (`armed`, `mode`). A switch whose effect is seen is done; an
    /// OFFBOARD switch is given up once a takeover (POSCTL) at or after its
    /// time has come.
    pub fn due(&mut self, now_ns: u64, armed: bool, mode: Px4Mode) -> Vec<PilotAction> {
        let takeovers: Vec<u64> = self
            .switches
            .iter()
            .filter(|s| s.action == PilotAction::SetMode(Px4Mode::Position))
            .map(|s| s.at_ns)
            .collect();
        let mut out = Vec::new();
        for s in &mut self.switches {
            if s.done || now_ns < s.at_ns {
                continue;
            }
            let seen = match s.action {
                PilotAction::Arm => armed,
                PilotAction::Disarm => !armed,
                PilotAction::SetMode(m) => mode == m,
            };
            if s.tried_ns.is_some() && seen {
                s.done = true;
                continue;
            }
            if s.action == PilotAction::SetMode(Px4Mode::Offboard)
                && takeovers.iter().any(|&t| t >= s.at_ns && now_ns >= t)
            {
                s.done = true;
                continue;
            }
            if s.tried_ns
                .is_none_or(|t| now_ns >= t.saturating_add(self.retry_ns))
            {
                s.tried_ns = Some(now_ns);
                out.push(s.action);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn arms_then_switches_retrying_a_refused_switch_then_takes_over() {
        let mut p = PilotScript::new(&Pilot {
            takeover_at_s: Some(5.0),
            ..Pilot::default()
        });
        let hold = Px4Mode::AutoLoiter;
        assert!(p.due(0, false, hold).is_empty());
        assert_eq!(p.due(500 * MS, false, hold), [PilotAction::Arm]);
        // Not seen yet: not repeated before the retry time.
        assert!(p.due(600 * MS, false, hold).is_empty());
        assert!(p.due(900 * MS, true, hold).is_empty());
        let off = PilotAction::SetMode(Px4Mode::Offboard);
        assert_eq!(p.due(1_000 * MS, true, hold), [off]);
        // Refused (no setpoint stream yet): tried again after retry_s.
        assert!(p.due(1_400 * MS, true, hold).is_empty());
        assert_eq!(p.due(1_500 * MS, true, hold), [off]);
        assert!(p.due(1_600 * MS, true, Px4Mode::Offboard).is_empty());
        // Taken: a later failsafe to hold is not undone by the pilot.
        assert!(p.due(3_000 * MS, true, hold).is_empty());
        assert_eq!(
            p.due(5_000 * MS, true, hold),
            [PilotAction::SetMode(Px4Mode::Position)]
        );
        assert!(p.due(5_100 * MS, true, Px4Mode::Position).is_empty());
        assert!(p.due(60_000 * MS, true, hold).is_empty());
    }

    #[test]
    fn an_injected_offboard_switch_after_a_takeover_is_retried_until_taken() {
        let mut p = PilotScript::new(&Pilot::default());
        let hold = Px4Mode::AutoLoiter;
        let off = PilotAction::SetMode(Px4Mode::Offboard);
        let pos = PilotAction::SetMode(Px4Mode::Position);
        p.due(500 * MS, false, hold);
        p.due(1_000 * MS, true, hold);
        assert!(p.due(1_100 * MS, true, Px4Mode::Offboard).is_empty());
        p.switch(14_000 * MS, pos);
        assert_eq!(p.due(14_000 * MS, true, Px4Mode::Offboard), [pos]);
        assert!(p.due(14_100 * MS, true, Px4Mode::Position).is_empty());
        p.switch(20_000 * MS, off);
        assert_eq!(
            p.due(20_000 * MS, true, Px4Mode::Position),
            [off],
            "not given up: the takeover came before it"
        );
        // Refused: tried again every retry_s.
        assert!(p.due(20_100 * MS, true, Px4Mode::Position).is_empty());
        assert_eq!(p.due(20_500 * MS, true, Px4Mode::Position), [off]);
        assert!(p.due(20_600 * MS, true, Px4Mode::Offboard).is_empty());
        assert!(p.due(30_000 * MS, true, hold).is_empty(), "done once taken");
    }

    #[test]
    fn a_refused_offboard_switch_is_given_up_at_the_takeover() {
        let mut p = PilotScript::new(&Pilot {
            takeover_at_s: Some(2.0),
            ..Pilot::default()
        });
        let hold = Px4Mode::AutoLoiter;
        p.due(500 * MS, false, hold);
        p.due(1_000 * MS, true, hold);
        assert_eq!(
            p.due(2_000 * MS, true, hold),
            [PilotAction::SetMode(Px4Mode::Position)]
        );
        assert!(p.due(3_000 * MS, true, Px4Mode::Position).is_empty());
    }
}
