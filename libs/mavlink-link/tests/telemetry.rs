//! Telemetry parsing of messages this crate builds. The round trips through
//! the emulated autopilot's NED/FRD encoding are in `uam-px4-emu`'s tests.

use uam_mavlink_link::Px4Mode;
use uam_mavlink_link::messages::{onboard_heartbeat, px4_heartbeat};
use uam_mavlink_link::telemetry::{Telemetry, parse_telemetry};

#[test]
fn heartbeat_decodes_mode_and_armed() {
    let msg = px4_heartbeat(Px4Mode::Offboard, true);
    let Some(Telemetry::Heartbeat(h)) = parse_telemetry(&msg) else {
        panic!()
    };
    assert!(h.armed && h.custom_mode_enabled && h.is_autopilot());
    assert_eq!(h.mode, Px4Mode::Offboard);
    let Some(Telemetry::Heartbeat(h)) = parse_telemetry(&onboard_heartbeat()) else {
        panic!()
    };
    assert!(!h.is_autopilot());
}
