//! Telemetry parsing of messages this crate builds. The round trips through
//! the emulated autopilot's NED/FRD encoding are in `uam-px4-emu`'s tests.

use uam_mavlink_link::Px4Mode;
use uam_mavlink_link::messages::{onboard_heartbeat, px4_current_mode, px4_heartbeat};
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

#[test]
fn current_mode_decodes_the_px4_mode_of_its_custom_mode_word() {
    for mode in [Px4Mode::Position, Px4Mode::Offboard, Px4Mode::AutoLoiter] {
        let msg = px4_current_mode(mode);
        let Some(Telemetry::CurrentMode(c)) = parse_telemetry(&msg) else {
            panic!("{msg:?}")
        };
        assert_eq!(c.mode, mode);
        assert_eq!(c.custom_mode, mode.to_custom_mode());
    }
    // PX4's custom_mode of POSCTL: main mode 3 in byte 2.
    let uam_mavlink_link::MavMessage::CURRENT_MODE(d) = px4_current_mode(Px4Mode::Position) else {
        panic!()
    };
    assert_eq!(d.custom_mode, 3 << 16);
    assert_eq!(d.intended_custom_mode, d.custom_mode);
}

#[test]
fn extended_sys_state_decodes_the_landed_state() {
    use uam_mavlink_link::mavlink::dialects::common::{
        EXTENDED_SYS_STATE_DATA, MavLandedState, MavVtolState,
    };
    for landed in [
        MavLandedState::MAV_LANDED_STATE_UNDEFINED,
        MavLandedState::MAV_LANDED_STATE_ON_GROUND,
        MavLandedState::MAV_LANDED_STATE_IN_AIR,
        MavLandedState::MAV_LANDED_STATE_TAKEOFF,
        MavLandedState::MAV_LANDED_STATE_LANDING,
    ] {
        let msg = uam_mavlink_link::MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_MC,
            landed_state: landed,
        });
        assert_eq!(parse_telemetry(&msg), Some(Telemetry::LandedState(landed)));
    }
}
