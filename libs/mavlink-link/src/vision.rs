//! External vision (motion capture) as PX4 takes it: the ODOMETRY message
//! (common, id 331) built from the stack's ENU/FLU pose, and read back.
//!
//! What PX4 does with it (`MavlinkReceiver::handle_message_odometry`, v1.14
//! and later, and the docs page "Using Vision or Motion Capture Systems for
//! Position Estimation"):
//! - `frame_id`: the pose is accepted in `MAV_FRAME_LOCAL_NED` (an
//!   earth-fixed frame aligned with north) and `MAV_FRAME_LOCAL_FRD` (an
//!   earth-fixed frame of arbitrary heading: a mocap room); newer versions
//!   also convert `LOCAL_ENU`/`LOCAL_FLU`. Anything else leaves the pose
//!   unused. We send `MAV_FRAME_LOCAL_FRD`: the mocap world's axes are not
//!   north, and EKF2 then fuses the position together with the EV yaw
//!   (`EKF2_EV_CTRL` bit 3).
//! - `q`: rotation from the body (FRD) to the local frame, `[w, x, y, z]`.
//! - `child_frame_id`: the frame of the velocity; PX4 uses the velocity only
//!   when it is finite. A mocap pose has none: NaN velocity and rates, with
//!   `child_frame_id = MAV_FRAME_BODY_FRD` (the only frame PX4 ≤ 1.13
//!   accepted without an error).
//! - Covariances: NaN means unknown (MAVLink: "assign NaN to the first
//!   element"); EKF2 then uses its EV noise parameters (`EKF2_EVP_NOISE`,
//!   `EKF2_EVA_NOISE`). Every element is NaN here, so that PX4, which reads
//!   the diagonal elements 0, 6, 11, 15, 18, 20, never sees a zero variance.
//! - `estimator_type`: `VISION`, `VIO`, `NAIVE` and `UNKNOWN` go to
//!   `vehicle_visual_odometry`, which EKF2 fuses; `MOCAP` goes to
//!   `vehicle_mocap_odometry`, which EKF2 does not read. So a motion-capture
//!   pose is sent as `MAV_ESTIMATOR_TYPE_VISION`, as the PX4 docs ask.
//! - `reset_counter`: a change tells EKF2 that the estimate jumped (it
//!   resets its position to the new sample instead of rejecting it).
//! - `quality`: 0–100 (−1 failed, 0 unknown); EKF2 fuses only at or above
//!   `EKF2_EV_QMIN` (0 by default: any).

use mavlink::dialects::common::{MavEstimatorType, MavFrame, MavMessage, ODOMETRY_DATA};
use uam_kinematics::frames::{
    enu_to_ned, ned_to_enu, quat_enu_flu_to_ned_frd, quat_ned_frd_to_enu_flu,
};

/// A body pose from an external system (motion capture), in the stack's frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisionPose {
    /// Sample time, µs (the stack clock).
    pub time_usec: u64,
    /// Position of the body in the world, ENU, m.
    pub position_enu_m: [f64; 3],
    /// Attitude quaternion `[w, x, y, z]`, body (FLU) to world (ENU).
    pub quat_wxyz: [f64; 4],
    /// Reset counter: incremented when the track restarts.
    pub reset_counter: u8,
    /// Quality, 0–100 (100: tracked).
    pub quality: i8,
}

/// ODOMETRY of a vision pose: pose in `MAV_FRAME_LOCAL_FRD` (position
/// `x = ENU y`, `y = ENU x`, `z = −ENU z`; `q` FRD body in the local
/// frame), velocity unknown (NaN, `child_frame_id = MAV_FRAME_BODY_FRD`),
/// covariances unknown (NaN), `estimator_type = MAV_ESTIMATOR_TYPE_VISION`.
pub fn vision_odometry(pose: &VisionPose) -> MavMessage {
    let p = enu_to_ned(pose.position_enu_m).map(|x| x as f32);
    let q = quat_enu_flu_to_ned_frd(pose.quat_wxyz).map(|x| x as f32);
    MavMessage::ODOMETRY(ODOMETRY_DATA {
        time_usec: pose.time_usec,
        x: p[0],
        y: p[1],
        z: p[2],
        q,
        vx: f32::NAN,
        vy: f32::NAN,
        vz: f32::NAN,
        rollspeed: f32::NAN,
        pitchspeed: f32::NAN,
        yawspeed: f32::NAN,
        pose_covariance: [f32::NAN; 21],
        velocity_covariance: [f32::NAN; 21],
        frame_id: MavFrame::MAV_FRAME_LOCAL_FRD,
        child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
        reset_counter: pose.reset_counter,
        estimator_type: MavEstimatorType::MAV_ESTIMATOR_TYPE_VISION,
        quality: pose.quality,
    })
}

/// The vision pose an ODOMETRY carries, as PX4's EKF2 would take it: a
/// finite position in `MAV_FRAME_LOCAL_FRD` or `MAV_FRAME_LOCAL_NED` (both
/// read as the stack's world, converted back to ENU), a finite non-zero
/// quaternion, and an estimator type that PX4 routes to EKF2 (`VISION`,
/// `VIO`, `NAIVE`, `UNKNOWN`). Anything else gives `None`.
pub fn parse_vision_odometry(d: &ODOMETRY_DATA) -> Option<VisionPose> {
    if !matches!(
        d.frame_id,
        MavFrame::MAV_FRAME_LOCAL_FRD | MavFrame::MAV_FRAME_LOCAL_NED
    ) || !matches!(
        d.estimator_type,
        MavEstimatorType::MAV_ESTIMATOR_TYPE_VISION
            | MavEstimatorType::MAV_ESTIMATOR_TYPE_VIO
            | MavEstimatorType::MAV_ESTIMATOR_TYPE_NAIVE
            | MavEstimatorType::MAV_ESTIMATOR_TYPE_UNKNOWN
    ) {
        return None;
    }
    let p = [d.x, d.y, d.z].map(f64::from);
    let q = d.q.map(f64::from);
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !p.iter().all(|x| x.is_finite()) || !norm.is_finite() || norm < 1e-6 {
        return None;
    }
    Some(VisionPose {
        time_usec: d.time_usec,
        position_enu_m: ned_to_enu(p),
        quat_wxyz: quat_ned_frd_to_enu_flu(q.map(|x| x / norm)),
        reset_counter: d.reset_counter,
        quality: d.quality,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;
    use uam_kinematics::frames::rpy_to_quat;

    fn data(m: &MavMessage) -> &ODOMETRY_DATA {
        match m {
            MavMessage::ODOMETRY(d) => d,
            other => panic!("not ODOMETRY: {other:?}"),
        }
    }

    #[test]
    fn a_north_facing_body_is_yaw_zero_in_frd() {
        // ENU (1, 2, 3), yaw 90° ENU (facing north): NED (2, 1, −3), yaw 0,
        // i.e. the identity quaternion.
        let pose = VisionPose {
            time_usec: 1_234_567,
            position_enu_m: [1.0, 2.0, 3.0],
            quat_wxyz: rpy_to_quat([0.0, 0.0, FRAC_PI_2]),
            reset_counter: 3,
            quality: 100,
        };
        let m = vision_odometry(&pose);
        let d = data(&m);
        assert_eq!((d.x, d.y, d.z), (2.0, 1.0, -3.0));
        for (got, want) in d.q.iter().zip([1.0, 0.0, 0.0, 0.0]) {
            assert!((got - want).abs() < 1e-6, "{:?}", d.q);
        }
        assert_eq!(d.frame_id, MavFrame::MAV_FRAME_LOCAL_FRD);
        assert_eq!(d.child_frame_id, MavFrame::MAV_FRAME_BODY_FRD);
        assert_eq!(
            d.estimator_type,
            MavEstimatorType::MAV_ESTIMATOR_TYPE_VISION
        );
        assert!(d.vx.is_nan() && d.rollspeed.is_nan());
        assert!(d.pose_covariance[0].is_nan() && d.velocity_covariance[0].is_nan());
        assert_eq!(
            (d.time_usec, d.reset_counter, d.quality),
            (1_234_567, 3, 100)
        );
        let back = parse_vision_odometry(d).expect("accepted");
        assert_eq!(back.position_enu_m, [1.0, 2.0, 3.0]);
        for (a, b) in back.quat_wxyz.iter().zip(pose.quat_wxyz) {
            assert!((a - b).abs() < 1e-6);
        }
    }

    #[test]
    fn an_east_facing_body_is_yaw_90_in_frd() {
        // ENU yaw 0 (facing east) is NED yaw +90°: q = (cos 45°, 0, 0, sin 45°).
        let m = vision_odometry(&VisionPose {
            time_usec: 0,
            position_enu_m: [0.0; 3],
            quat_wxyz: [1.0, 0.0, 0.0, 0.0],
            reset_counter: 0,
            quality: 100,
        });
        let h = std::f32::consts::FRAC_1_SQRT_2;
        for (got, want) in data(&m).q.iter().zip([h, 0.0, 0.0, h]) {
            assert!((got - want).abs() < 1e-6, "{:?}", data(&m).q);
        }
    }

    #[test]
    fn poses_ekf2_would_not_fuse_are_refused() {
        let good = data(&vision_odometry(&VisionPose {
            time_usec: 1,
            position_enu_m: [0.5; 3],
            quat_wxyz: [1.0, 0.0, 0.0, 0.0],
            reset_counter: 0,
            quality: 100,
        }))
        .clone();
        assert!(parse_vision_odometry(&good).is_some());
        let mocap = ODOMETRY_DATA {
            estimator_type: MavEstimatorType::MAV_ESTIMATOR_TYPE_MOCAP,
            ..good.clone()
        };
        assert!(parse_vision_odometry(&mocap).is_none());
        let body = ODOMETRY_DATA {
            frame_id: MavFrame::MAV_FRAME_BODY_FRD,
            ..good.clone()
        };
        assert!(parse_vision_odometry(&body).is_none());
        let nan = ODOMETRY_DATA {
            x: f32::NAN,
            ..good.clone()
        };
        assert!(parse_vision_odometry(&nan).is_none());
        let zero_q = ODOMETRY_DATA {
            q: [0.0; 4],
            ..good.clone()
        };
        assert!(parse_vision_odometry(&zero_q).is_none());
        let ned = ODOMETRY_DATA {
            frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
            ..good
        };
        assert!(parse_vision_odometry(&ned).is_some());
    }
}
