//! What MAVSDK and ground stations read from a PX4 at connection and in
//! flight besides the pose: SYS_STATUS, EXTENDED_SYS_STATE,
//! GLOBAL_POSITION_INT, HOME_POSITION, AUTOPILOT_VERSION and TIMESYNC's
//! answer, encoded as PX4's streams do (`src/modules/mavlink/streams/*.hpp`,
//! `mavlink_main.cpp` for the capabilities, `mavlink_timesync.cpp`).

use uam_kinematics::frames::{enu_to_ned, yaw_enu_to_ned};
use uam_mavlink_link::mavlink::dialects::common::{
    AUTOPILOT_VERSION_DATA, EXTENDED_SYS_STATE_DATA, GLOBAL_POSITION_INT_DATA, HOME_POSITION_DATA,
    MavLandedState, MavMessage, MavProtocolCapability, MavSysStatusSensor, MavVtolState,
    SYS_STATUS_DATA, TIMESYNC_DATA,
};

use crate::emulator::PlantState;

/// PX4's mean earth radius (`CONSTANTS_RADIUS_OF_EARTH`), m.
const EARTH_RADIUS_M: f64 = 6_371_000.0;

/// Where the local frame's origin is on the earth (the EKF origin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoOrigin {
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Altitude above mean sea level, m.
    pub alt_amsl_m: f64,
}

impl Default for GeoOrigin {
    /// PX4 SITL's default home (`PX4_HOME_LAT`, `_LON`, `_ALT`): Zürich.
    fn default() -> Self {
        Self {
            lat_deg: 47.397742,
            lon_deg: 8.545594,
            alt_amsl_m: 488.0,
        }
    }
}

impl GeoOrigin {
    /// Latitude, longitude (degrees) and altitude AMSL (m) of a local ENU
    /// position: the plane projection about the origin PX4 uses for small
    /// distances.
    pub fn to_global(&self, enu: [f64; 3]) -> (f64, f64, f64) {
        let lat0 = self.lat_deg.to_radians();
        let lat = self.lat_deg + (enu[1] / EARTH_RADIUS_M).to_degrees();
        let lon = self.lon_deg + (enu[0] / (EARTH_RADIUS_M * lat0.cos())).to_degrees();
        (lat, lon, self.alt_amsl_m + enu[2])
    }
}

fn deg_e7(d: f64) -> i32 {
    (d * 1e7).round() as i32
}

fn mm(m: f64) -> i32 {
    (m * 1e3)
        .round()
        .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
}

fn cm_s(v: f64) -> i16 {
    (v * 100.0).round().clamp(-32767.0, 32767.0) as i16
}

/// SYS_STATUS of the emulated autopilot: IMU, attitude and position control
/// and motor outputs present and healthy; the position source (vision, or
/// GPS when no vision is needed) healthy while the estimate is valid; the
/// pre-arm check healthy when arming would pass in the current mode. No
/// battery information (voltage and current unknown).
pub fn sys_status(vision: bool, position_valid: bool, armable: bool) -> MavMessage {
    use MavSysStatusSensor as S;
    let base = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | S::MAV_SYS_STATUS_AHRS
        | S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
        | S::MAV_SYS_STATUS_SENSOR_YAW_POSITION
        | S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
    let source = if vision {
        S::MAV_SYS_STATUS_SENSOR_VISION_POSITION
    } else {
        S::MAV_SYS_STATUS_SENSOR_GPS
    };
    let present = base | source | S::MAV_SYS_STATUS_PREARM_CHECK;
    let mut health = base;
    if position_valid {
        health |= source;
    }
    if armable {
        health |= S::MAV_SYS_STATUS_PREARM_CHECK;
    }
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: present,
        onboard_control_sensors_enabled: present,
        onboard_control_sensors_health: health,
        voltage_battery: u16::MAX,
        current_battery: -1,
        battery_remaining: -1,
        ..SYS_STATUS_DATA::DEFAULT
    })
}

/// EXTENDED_SYS_STATE of a multicopter in `landed`.
pub fn extended_sys_state(landed: MavLandedState) -> MavMessage {
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        landed_state: landed,
    })
}

/// GLOBAL_POSITION_INT of the estimate, `home_up_m` being home's height (ENU).
pub fn global_position_int(
    time_boot_ms: u32,
    origin: &GeoOrigin,
    estimate: &PlantState,
    home_up_m: f64,
) -> MavMessage {
    let (lat, lon, alt) = origin.to_global(estimate.position_enu_m);
    let v = enu_to_ned(estimate.velocity_enu_mps);
    let hdg = yaw_enu_to_ned(estimate.rpy_rad[2])
        .to_degrees()
        .rem_euclid(360.0);
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms,
        lat: deg_e7(lat),
        lon: deg_e7(lon),
        alt: mm(alt),
        relative_alt: mm(estimate.position_enu_m[2] - home_up_m),
        vx: cm_s(v[0]),
        vy: cm_s(v[1]),
        vz: cm_s(v[2]),
        hdg: ((hdg * 100.0).round() as u16) % 36_000,
    })
}

/// HOME_POSITION of home at `home_enu`.
pub fn home_position(time_usec: u64, origin: &GeoOrigin, home_enu: [f64; 3]) -> MavMessage {
    let (lat, lon, alt) = origin.to_global(home_enu);
    let ned = enu_to_ned(home_enu);
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: deg_e7(lat),
        longitude: deg_e7(lon),
        altitude: mm(alt),
        x: ned[0] as f32,
        y: ned[1] as f32,
        z: ned[2] as f32,
        q: [1.0, 0.0, 0.0, 0.0],
        approach_x: 0.0,
        approach_y: 0.0,
        approach_z: 0.0,
        time_usec,
    })
}

/// The PX4 version the emulator announces: v1.15.0, official release,
/// packed as PX4 packs it (major, minor, patch, type in bytes 3 to 0).
pub const FLIGHT_SW_VERSION: u32 = (1 << 24) | (15 << 16) | 0xFF;

/// AUTOPILOT_VERSION with the capabilities of the emulator: MAVLink 2,
/// bytewise-encoded parameters, SET_POSITION_TARGET_LOCAL_NED (no
/// missions, no FTP, no COMMAND_INT: a client does not try them).
pub fn autopilot_version(system_id: u8) -> MavMessage {
    use MavProtocolCapability as C;
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: C::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
        uid: 0x5541_4d00_0000_0000 | u64::from(system_id),
        flight_sw_version: FLIGHT_SW_VERSION,
        ..AUTOPILOT_VERSION_DATA::DEFAULT
    })
}

/// The answer to a TIMESYNC request (`tc1` 0): our time in ns as `tc1`,
/// theirs echoed in `ts1`, addressed to the sender (PX4's
/// `MavlinkTimesync::handle_message`). `None` for a message that is itself
/// an answer.
pub fn timesync_reply(req: &TIMESYNC_DATA, now_ns: u64, to: (u8, u8)) -> Option<MavMessage> {
    (req.tc1 == 0).then(|| {
        MavMessage::TIMESYNC(TIMESYNC_DATA {
            tc1: i64::try_from(now_ns).unwrap_or(i64::MAX),
            ts1: req.ts1,
            target_system: to.0,
            target_component: to.1,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn global_position_of_a_local_offset() {
        let o = GeoOrigin::default();
        // 111.2 m north is 0.001° of latitude; east shrinks with cos(lat).
        let (lat, lon, alt) = o.to_global([0.0, 111.19, 2.0]);
        assert!((lat - (o.lat_deg + 0.001)).abs() < 1e-6);
        assert!((lon - o.lon_deg).abs() < 1e-12);
        assert!((alt - 490.0).abs() < 1e-9);
        let (_, lon, _) = o.to_global([75.28, 0.0, 0.0]);
        assert!((lon - (o.lon_deg + 0.001)).abs() < 1e-5, "{lon}");
        let MavMessage::GLOBAL_POSITION_INT(g) = global_position_int(
            7,
            &o,
            &PlantState {
                position_enu_m: [0.0, 0.0, 3.0],
                velocity_enu_mps: [1.0, 0.0, -0.5],
                ..PlantState::default()
            },
            1.0,
        ) else {
            panic!()
        };
        assert_eq!((g.alt, g.relative_alt), (491_000, 2_000));
        assert_eq!((g.vx, g.vy, g.vz), (0, 100, 50));
        assert_eq!(g.hdg, 9_000, "ENU yaw 0 faces east");
    }
}
