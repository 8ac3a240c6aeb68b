//! Foxglove's JSON building blocks: times, vectors, quaternions, poses,
//! colours, transforms, entities; and the guard that keeps non-finite
//! numbers out of a message.

use nalgebra::{Matrix3, Vector3};
use serde_json::{Map, Value, json};
use uam_kinematics::frames::matrix_to_quat;
use uam_kinematics::rotation::rpy_to_matrix;

use crate::{Out, frames};

pub(crate) fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Appends a message unless it holds a `null` (a non-finite number that
/// got through: JSON cannot carry it and the schemas have no nulls).
pub(crate) fn push(out: &mut Vec<Out>, topic: &'static str, time_ns: u64, v: Value) {
    if has_null(&v) {
        return;
    }
    if let Ok(json) = serde_json::to_vec(&v) {
        out.push(Out {
            topic,
            time_ns,
            json,
        });
    }
}

pub(crate) fn has_null(v: &Value) -> bool {
    match v {
        Value::Null => true,
        Value::Array(a) => a.iter().any(has_null),
        Value::Object(m) => m.values().any(has_null),
        _ => false,
    }
}

pub(crate) const NS_PER_S: u64 = 1_000_000_000;

/// A Foxglove `time`: `{sec, nsec}`.
pub(crate) fn time(t_ns: u64) -> Value {
    json!({ "sec": t_ns / NS_PER_S, "nsec": t_ns % NS_PER_S })
}

pub(crate) fn vec3(v: &Vector3<f64>) -> Value {
    json!({ "x": v.x, "y": v.y, "z": v.z })
}

/// A Foxglove quaternion `{x, y, z, w}` of a rotation matrix.
pub(crate) fn quat(r: &Matrix3<f64>) -> Value {
    let [w, x, y, z] = matrix_to_quat(r);
    json!({ "x": x, "y": y, "z": z, "w": w })
}

pub(crate) fn pose(p: &Vector3<f64>, r: &Matrix3<f64>) -> Value {
    json!({ "position": vec3(p), "orientation": quat(r) })
}

pub(crate) fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": a })
}

pub(crate) fn transform(
    stamp: &Value,
    parent: &str,
    child: &str,
    origin: &Vector3<f64>,
    rotation: &Matrix3<f64>,
) -> Value {
    json!({
        "timestamp": stamp,
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": vec3(origin),
        "rotation": quat(rotation),
    })
}

/// A `foxglove.PoseInFrame` in `world`, if the pose is finite.
pub(crate) fn pose_in_world(stamp: &Value, p: [f64; 3], rpy: [f64; 3]) -> Option<Value> {
    (finite(&p) && finite(&rpy)).then(|| {
        json!({
            "timestamp": stamp,
            "frame_id": frames::WORLD,
            "pose": pose(&Vector3::from(p), &rpy_to_matrix(rpy)),
        })
    })
}

/// A `foxglove.SceneEntity` with every required field and no primitives.
pub(crate) fn entity(
    stamp: &Value,
    frame: &str,
    id: &str,
    frame_locked: bool,
) -> Map<String, Value> {
    let mut m = Map::new();
    m.insert("timestamp".into(), stamp.clone());
    m.insert("frame_id".into(), json!(frame));
    m.insert("id".into(), json!(id));
    // Zero lifetime: the entity stays until replaced or deleted.
    m.insert("lifetime".into(), json!({ "sec": 0, "nsec": 0 }));
    m.insert("frame_locked".into(), json!(frame_locked));
    for k in [
        "metadata",
        "arrows",
        "cubes",
        "spheres",
        "cylinders",
        "lines",
        "triangles",
        "texts",
        "models",
    ] {
        m.insert(k.into(), json!([]));
    }
    m
}
