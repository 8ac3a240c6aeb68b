//! The geometry of `/scene`: the vehicle, the arm's segments, the gripper,
//! the target and its platform.

use std::f64::consts::PI;

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde_json::{Value, json};
use uam_kinematics::rotation::rpy_to_matrix;
use uam_kinematics::{UamModel, arm_fk};
use uam_msgs::{InvalidReasons, UamState};

use crate::json::{color, entity, finite, pose, vec3};
use crate::{Frame, SceneBuilder, frames, relative};

/// Size of the drawn vehicle: a box of this side and height, m, with four
/// rotors on the diagonals.
const VEHICLE_SIZE_M: [f64; 3] = [0.20, 0.20, 0.06];
/// Rotor centres from the body centre along x and y, m.
const ROTOR_OFFSET_M: f64 = 0.17;
/// Rotor disc diameter, m.
const ROTOR_DIAMETER_M: f64 = 0.20;
/// Diameter of a drawn arm link, m.
const LINK_DIAMETER_M: f64 = 0.02;
/// Diameter of the drawn gripper, m.
const GRIPPER_DIAMETER_M: f64 = 0.04;
/// Diameter of the drawn target, m.
const TARGET_DIAMETER_M: f64 = 0.05;
/// Half the side of the drawn platform's square top, m (the simulator's
/// platform is as large); its top is under the target's centre by the
/// target's radius.
const PLATFORM_HALF_SIZE_M: f64 = 0.25;
/// Thickness of the drawn platform, m.
const PLATFORM_THICKNESS_M: f64 = 0.02;

/// A segment of the drawn arm, fixed in the frame it is drawn in.
#[derive(Debug, Clone)]
pub(crate) struct Segment {
    /// Frame id the segment moves with.
    frame: String,
    /// Entity id.
    id: String,
    /// The segment's far end in that frame (the other end is its origin), m.
    from: Vector3<f64>,
}

impl SceneBuilder {
    /// `/scene`: the vehicle, the arm's links and the gripper (each fixed
    /// in its frame, so they follow `/tf` between updates), the target, and
    /// the platform under it while the gripper is open (deleted while it
    /// holds the target, which then moves with the EE).
    pub(crate) fn scene(&mut self, s: &UamState, stamp: &Value) -> Value {
        let mut entities = vec![vehicle(stamp)];
        let grey = color(0.55, 0.55, 0.6, 1.0);
        for seg in &self.segments {
            let mut e = entity(stamp, &seg.frame, &seg.id, true);
            if let Some(c) = cylinder_from_origin(&seg.from, LINK_DIAMETER_M, &grey) {
                e.insert("cylinders".into(), json!([c]));
            }
            entities.push(Value::Object(e));
        }
        let closed = s.gripper_closed != 0;
        let mut g = entity(stamp, frames::EE, "gripper", true);
        let gc = if closed {
            color(0.9, 0.15, 0.1, 1.0)
        } else {
            color(0.1, 0.75, 0.2, 1.0)
        };
        g.insert(
            "spheres".into(),
            json!([{
                "pose": pose(&Vector3::zeros(), &Matrix3::identity()),
                "size": vec3(&Vector3::repeat(GRIPPER_DIAMETER_M)),
                "color": gc,
            }]),
        );
        g.insert(
            "metadata".into(),
            json!([{ "key": "gripper", "value": if closed { "closed" } else { "open" } }]),
        );
        entities.push(Value::Object(g));

        let target_ok = finite(&s.target_position_w_m) && finite(&s.target_rpy_rad);
        if target_ok {
            let stale = s.reasons().contains(InvalidReasons::TARGET_STALE);
            let tc = if stale {
                color(0.5, 0.5, 0.5, 0.6)
            } else {
                color(1.0, 0.55, 0.0, 1.0)
            };
            let p = Vector3::from(s.target_position_w_m);
            let mut e = entity(stamp, frames::WORLD, "target", false);
            e.insert(
                "spheres".into(),
                json!([{
                    "pose": pose(&p, &rpy_to_matrix(s.target_rpy_rad)),
                    "size": vec3(&Vector3::repeat(TARGET_DIAMETER_M)),
                    "color": tc,
                }]),
            );
            entities.push(Value::Object(e));
        }
        let mut deletions = Vec::new();
        if target_ok && !closed {
            let p = Vector3::from(s.target_position_w_m);
            let centre = p - Vector3::new(
                0.0,
                0.0,
                0.5 * TARGET_DIAMETER_M + 0.5 * PLATFORM_THICKNESS_M,
            );
            let yaw = Rotation3::from_axis_angle(&Vector3::z_axis(), s.target_rpy_rad[2]);
            let mut e = entity(stamp, frames::WORLD, "platform", false);
            e.insert(
                "cubes".into(),
                json!([{
                    "pose": pose(&centre, yaw.matrix()),
                    "size": vec3(&Vector3::new(
                        2.0 * PLATFORM_HALF_SIZE_M,
                        2.0 * PLATFORM_HALF_SIZE_M,
                        PLATFORM_THICKNESS_M,
                    )),
                    "color": color(0.35, 0.3, 0.25, 0.8),
                }]),
            );
            entities.push(Value::Object(e));
            self.platform_drawn = true;
        } else if self.platform_drawn {
            deletions.push(json!({ "timestamp": stamp, "type": 0, "id": "platform" }));
            self.platform_drawn = false;
        }
        json!({ "deletions": deletions, "entities": entities })
    }
}

/// The drawn segments of the arm: the mount (body origin to arm base, in
/// `arm_base`), each link (previous frame's origin to its own, in its DH
/// frame, where that point is constant) and the tool offset (in `ee`).
pub(crate) fn arm_segments(model: &UamModel) -> Vec<Segment> {
    let n = model.n_joints();
    let Ok(arm) = arm_fk(model, &vec![0.0; n]) else {
        return Vec::new();
    };
    let mut segs = Vec::new();
    let mut add = |frame: String, id: String, parent: &Frame, child: &Frame| {
        // The parent's origin seen from the child.
        let rel = relative(child, parent);
        if rel.origin.norm() > 1e-9 {
            segs.push(Segment {
                frame,
                id,
                from: rel.origin,
            });
        }
    };
    add(
        frames::ARM_BASE.to_owned(),
        "mount".to_owned(),
        &Frame::identity(),
        &arm.base,
    );
    let mut parent = arm.base;
    for (i, f) in arm.links.iter().enumerate() {
        add(frames::link(i + 1), format!("link{}", i + 1), &parent, f);
        parent = *f;
    }
    add(frames::EE.to_owned(), "tool".to_owned(), &parent, &arm.ee);
    segs
}

/// A cylinder from the frame's origin to `to`, or `None` for a zero length.
fn cylinder_from_origin(to: &Vector3<f64>, diameter: f64, c: &Value) -> Option<Value> {
    let len = to.norm();
    if !(len > 1e-9 && len.is_finite()) {
        return None;
    }
    let dir = to / len;
    let q = UnitQuaternion::rotation_between(&Vector3::z(), &dir)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI));
    let r = q.to_rotation_matrix();
    Some(json!({
        "pose": pose(&(to * 0.5), r.matrix()),
        "size": vec3(&Vector3::new(diameter, diameter, len)),
        "bottom_scale": 1.0,
        "top_scale": 1.0,
        "color": c,
    }))
}

/// The vehicle, fixed in `body`: a box, four rotor discs on the diagonals
/// with arms to them, and an arrow along the body's forward (+x) axis.
fn vehicle(stamp: &Value) -> Value {
    let mut e = entity(stamp, frames::BODY, "vehicle", true);
    let id = Matrix3::identity();
    e.insert(
        "cubes".into(),
        json!([{
            "pose": pose(&Vector3::zeros(), &id),
            "size": vec3(&Vector3::from(VEHICLE_SIZE_M)),
            "color": color(0.2, 0.25, 0.35, 1.0),
        }]),
    );
    let d = ROTOR_OFFSET_M;
    let h = 0.5 * VEHICLE_SIZE_M[2];
    let corners = [[d, d], [d, -d], [-d, d], [-d, -d]];
    let rotors: Vec<Value> = corners
        .iter()
        .map(|[x, y]| {
            json!({
                "pose": pose(&Vector3::new(*x, *y, h + 0.01), &id),
                "size": vec3(&Vector3::new(ROTOR_DIAMETER_M, ROTOR_DIAMETER_M, 0.01)),
                "bottom_scale": 1.0,
                "top_scale": 1.0,
                "color": color(0.3, 0.6, 0.9, 0.5),
            })
        })
        .collect();
    e.insert("cylinders".into(), json!(rotors));
    let mut points = Vec::new();
    for [x, y] in corners {
        points.push(vec3(&Vector3::new(0.0, 0.0, h)));
        points.push(vec3(&Vector3::new(x, y, h)));
    }
    e.insert(
        "lines".into(),
        json!([{
            "type": 2,
            "pose": pose(&Vector3::zeros(), &id),
            "thickness": 0.015,
            "scale_invariant": false,
            "points": points,
            "color": color(0.2, 0.25, 0.35, 1.0),
            "colors": [],
            "indices": [],
        }]),
    );
    e.insert(
        "arrows".into(),
        json!([{
            "pose": pose(&Vector3::new(0.0, 0.0, h), &id),
            "shaft_length": 0.2,
            "shaft_diameter": 0.01,
            "head_length": 0.05,
            "head_diameter": 0.03,
            "color": color(0.9, 0.2, 0.2, 1.0),
        }]),
    );
    Value::Object(e)
}
