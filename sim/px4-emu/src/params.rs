//! The parameters the emulated autopilot uses, served with the MAVLink
//! parameter protocol as PX4 serves them (`src/modules/mavlink/mavlink_parameters.cpp`):
//! PARAM_REQUEST_LIST sends every one, PARAM_REQUEST_READ one (by name, or
//! by index when the index is not −1), PARAM_SET sets one and answers with
//! its new value; an unknown name is ignored. Integer parameters are
//! encoded bytewise in the float field (`MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE`,
//! as PX4 announces in AUTOPILOT_VERSION).
//!
//! The values live in [`EmulatorConfig`]: setting a parameter changes the
//! emulator's behaviour at once. Names, units and types are PX4's.

use uam_mavlink_link::mavlink::dialects::common::{MavParamType, PARAM_VALUE_DATA};

use crate::emulator::EmulatorConfig;
use crate::failsafe::OffboardLossAction;

/// A parameter's value, typed as PX4 types it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamValue {
    /// `MAV_PARAM_TYPE_INT32`.
    Int(i32),
    /// `MAV_PARAM_TYPE_REAL32`.
    Real(f32),
}

impl ParamValue {
    /// The wire's float field and type (integers bytewise).
    pub fn encode(self) -> (f32, MavParamType) {
        match self {
            Self::Int(i) => (f32::from_bits(i as u32), MavParamType::MAV_PARAM_TYPE_INT32),
            Self::Real(r) => (r, MavParamType::MAV_PARAM_TYPE_REAL32),
        }
    }

    /// The value of a wire float of type `t`, `None` for a type we do not use.
    pub fn decode(v: f32, t: MavParamType) -> Option<Self> {
        match t {
            MavParamType::MAV_PARAM_TYPE_INT32 => Some(Self::Int(v.to_bits() as i32)),
            MavParamType::MAV_PARAM_TYPE_REAL32 => Some(Self::Real(v)),
            _ => None,
        }
    }
}

type Get = fn(&EmulatorConfig) -> ParamValue;
type Set = fn(&mut EmulatorConfig, ParamValue) -> bool;

fn real(v: ParamValue) -> Option<f64> {
    match v {
        ParamValue::Real(r) if r.is_finite() => Some(f64::from(r)),
        _ => None,
    }
}

fn ns_of_s(s: f64) -> Option<u64> {
    (s >= 0.0).then(|| (s * 1e9).round() as u64)
}

macro_rules! real_param {
    ($name:literal, $field:ident, $min:expr) => {
        (
            $name,
            (|c: &EmulatorConfig| ParamValue::Real(c.position_control.$field as f32)) as Get,
            (|c: &mut EmulatorConfig, v: ParamValue| match real(v) {
                Some(x) if x >= $min => {
                    c.position_control.$field = x;
                    true
                }
                _ => false,
            }) as Set,
        )
    };
}

/// The parameters in PX4's order of the list (alphabetical).
const PARAMS: &[(&str, Get, Set)] = &[
    (
        "COM_DISARM_LAND",
        |c| ParamValue::Real((c.disarm_after_land_ns as f64 * 1e-9) as f32),
        |c, v| match real(v).and_then(ns_of_s) {
            Some(ns) => {
                c.disarm_after_land_ns = ns;
                true
            }
            None => false,
        },
    ),
    (
        "COM_OBL_RC_ACT",
        |c| ParamValue::Int(c.offboard_loss_action.param()),
        |c, v| match v {
            ParamValue::Int(i) if (0..=7).contains(&i) => {
                c.offboard_loss_action = OffboardLossAction::from_param(i);
                true
            }
            _ => false,
        },
    ),
    (
        "COM_OF_LOSS_T",
        |c| ParamValue::Real((c.offboard_loss_timeout_ns as f64 * 1e-9) as f32),
        |c, v| match real(v).filter(|s| *s <= 60.0).and_then(ns_of_s) {
            Some(ns) => {
                c.offboard_loss_timeout_ns = ns;
                true
            }
            None => false,
        },
    ),
    (
        "EKF2_NOAID_TOUT",
        // µs, as PX4.
        |c| ParamValue::Int((c.external_vision.timeout_ns / 1_000).min(i32::MAX as u64) as i32),
        |c, v| match v {
            ParamValue::Int(us) if us >= 0 => {
                c.external_vision.timeout_ns = us as u64 * 1_000;
                true
            }
            _ => false,
        },
    ),
    (
        "MC_YAWRATE_MAX",
        // deg/s, as PX4.
        |c| ParamValue::Real(c.position_control.yaw_rate_max_radps.to_degrees() as f32),
        |c, v| match real(v) {
            Some(d) if d > 0.0 => {
                c.position_control.yaw_rate_max_radps = d.to_radians();
                true
            }
            _ => false,
        },
    ),
    real_param!("MC_YAW_P", yaw_p, 0.0),
    real_param!("MIS_TAKEOFF_ALT", takeoff_alt_m, 0.0),
    real_param!("MPC_LAND_SPEED", land_speed_mps, 0.0),
    real_param!("MPC_TKO_SPEED", takeoff_speed_mps, 0.0),
    real_param!("MPC_XY_P", xy_p, 0.0),
    real_param!("MPC_XY_VEL_MAX", xy_vel_max_mps, 0.0),
    real_param!("MPC_Z_P", z_p, 0.0),
    real_param!("MPC_Z_VEL_MAX_DN", z_vel_max_dn_mps, 0.0),
    real_param!("MPC_Z_VEL_MAX_UP", z_vel_max_up_mps, 0.0),
];

/// How many parameters there are.
pub fn count() -> usize {
    PARAMS.len()
}

/// The index of parameter `name`.
pub fn index_of(name: &str) -> Option<usize> {
    PARAMS.iter().position(|(n, _, _)| *n == name)
}

/// The name of parameter `index`.
pub fn name_of(index: usize) -> Option<&'static str> {
    PARAMS.get(index).map(|(n, _, _)| *n)
}

/// The value of parameter `index`.
pub fn get(config: &EmulatorConfig, index: usize) -> Option<ParamValue> {
    PARAMS.get(index).map(|(_, g, _)| g(config))
}

/// Sets parameter `index`; `false` when the value is out of range or of
/// the wrong type (the value stays).
pub fn set(config: &mut EmulatorConfig, index: usize, value: ParamValue) -> bool {
    PARAMS.get(index).is_some_and(|(_, _, s)| s(config, value))
}

/// PARAM_VALUE of parameter `index`.
pub fn param_value(config: &EmulatorConfig, index: usize) -> Option<PARAM_VALUE_DATA> {
    let (name, g, _) = PARAMS.get(index)?;
    let (param_value, param_type) = g(config).encode();
    Some(PARAM_VALUE_DATA {
        param_value,
        param_count: PARAMS.len() as u16,
        param_index: index as u16,
        param_id: (*name).into(),
        param_type,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_reads_back_what_was_set_and_refuses_nonsense() {
        let mut c = EmulatorConfig::default();
        for i in 0..count() {
            let v = get(&c, i).unwrap();
            assert!(
                set(&mut c, i, v),
                "{} takes its own value",
                name_of(i).unwrap()
            );
            assert_eq!(get(&c, i), Some(v));
            assert!(!set(&mut c, i, ParamValue::Real(f32::NAN)));
        }
        let i = index_of("COM_OBL_RC_ACT").unwrap();
        assert_eq!(get(&c, i), Some(ParamValue::Int(0)), "PX4's default");
        assert!(set(&mut c, i, ParamValue::Int(5)));
        assert_eq!(c.offboard_loss_action, OffboardLossAction::Hold);
        assert!(!set(&mut c, i, ParamValue::Int(8)));
        let t = index_of("COM_OF_LOSS_T").unwrap();
        assert_eq!(get(&c, t), Some(ParamValue::Real(1.0)));
        assert!(set(&mut c, t, ParamValue::Real(0.5)));
        assert_eq!(c.offboard_loss_timeout_ns, 500_000_000);
        // Bytewise: 5 as an int is not 5.0 as a float.
        let (f, ty) = ParamValue::Int(5).encode();
        assert_eq!(ty, MavParamType::MAV_PARAM_TYPE_INT32);
        assert_eq!(f.to_bits(), 5);
        assert_eq!(ParamValue::decode(f, ty), Some(ParamValue::Int(5)));
        let names: Vec<_> = (0..count()).map(|i| name_of(i).unwrap()).collect();
        let mut sorted = names.clone();
        sorted.sort_unstable();
        assert_eq!(names, sorted);
    }
}
