//! The bus settings of an airframe file in `uam-servo-bus`'s types: one
//! place shared by the arm driver and the simulator's emulated servos, so
//! that both see the same ids, offsets, ticks and MIT ranges.

use uam_servo_bus::ak::{MitRanges, Range};
use uam_servo_bus::dynamixel::table::CURRENT_UNIT_MA_XM430;
use uam_servo_bus::dynamixel::table::TickScale;
use uam_servo_bus::{GripperConfig, JointMapping};

use crate::{Airframe, AkParams, Bus};

/// The joint-to-servo mapping of every joint (ids, offsets, directions, scales).
pub fn joint_mappings(a: &Airframe) -> Vec<JointMapping> {
    a.arm
        .joints
        .iter()
        .map(|j| JointMapping {
            servo_id: j.servo_id(),
            offset_rad: j.offset_rad,
            direction: f64::from(j.direction),
            scale: j.scale,
        })
        .collect()
}

/// The Dynamixel tick scale of a bus.
pub fn tick_scale(bus: &Bus) -> TickScale {
    TickScale {
        ticks_per_rev: bus.ticks_per_rev,
        zero_tick: i32::try_from(bus.zero_tick).unwrap_or(2048),
        max_tick: i32::try_from(bus.ticks_per_rev.saturating_sub(1)).unwrap_or(4095),
        ..TickScale::default()
    }
}

/// The gripper servo of `arm.gripper` (an XM430: 2.69 mA per current
/// unit), if the airframe has one on a Dynamixel bus. An AK (CAN) bus has
/// no Dynamixel gripper: `None`, whatever `arm.gripper` says.
pub fn gripper_config(a: &Airframe) -> Option<GripperConfig> {
    if a.arm.bus.kind != crate::BusKind::Dynamixel {
        return None;
    }
    a.arm.gripper.as_ref().map(|g| GripperConfig {
        servo_id: g.servo_id,
        open_rad: g.open_rad,
        closed_rad: g.closed_rad,
        current_limit_ma: g.current_limit_ma,
        hold_margin_rad: g.hold_margin_rad,
        hold_current_fraction: g.hold_current_fraction,
        current_unit_ma: CURRENT_UNIT_MA_XM430,
    })
}

/// The AK MIT-mode field ranges of a bus.
pub fn mit_ranges(ak: &AkParams) -> MitRanges {
    MitRanges {
        p: Range::new(-ak.p_max_rad, ak.p_max_rad),
        v: Range::new(-ak.v_max_radps, ak.v_max_radps),
        kp: Range::new(0.0, ak.kp_max),
        kd: Range::new(0.0, ak.kd_max),
        t: Range::new(-ak.t_max_nm, ak.t_max_nm),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_airframe_maps_to_x_series_defaults() {
        let a = Airframe::paper();
        let m = joint_mappings(&a);
        assert_eq!(
            m.iter().map(|j| j.servo_id).collect::<Vec<_>>(),
            [1, 2, 3, 4]
        );
        assert!(
            m.iter()
                .all(|j| j.direction == 1.0 && j.scale == 1.0 && j.offset_rad == 0.0)
        );
        let t = tick_scale(&a.arm.bus);
        assert_eq!(
            (t.ticks_per_rev, t.zero_tick, t.max_tick),
            (4096, 2048, 4095)
        );
        let r = mit_ranges(&a.arm.bus.ak);
        assert_eq!(r, MitRanges::AK80_9);
    }
}
