//! The stack's messages as Foxglove well-known-schema messages, for the
//! extra channels of a recording that Foxglove shows in its 3D panel.
//!
//! A recorder opens one MCAP channel per [`Channel`] of [`channels`]
//! (schema encoding [`SCHEMA_ENCODING`], message encoding
//! [`MESSAGE_ENCODING`]), feeds the stack's messages to a [`SceneBuilder`]
//! and writes each [`Out`] it gets back on the channel of its topic.
//!
//! | topic | schema | from | when |
//! |---|---|---|---|
//! | `/tf` | `foxglove.FrameTransforms` | `state` | every state |
//! | `/ee`, `/target` | `foxglove.PoseInFrame` | `state` | every state |
//! | `/joints` | `foxglove.JointStates` | `state` | every state |
//! | `/scene` | `foxglove.SceneUpdate` | `state` | at most every [`SCENE_PERIOD_NS`] of stamp |
//! | `/limits` | `uam.Limits` | the airframe | with the scene |
//! | `/log` | `foxglove.Log` | `health/<service>` | on a change of state or detail |
//! | `/latency` | `uam.HopLatency` | `trace/hops` | every trace |
//!
//! Frames: `world` (ENU) → `body` (FLU) → `arm_base` → `link1` … `linkN`
//! → `ee`, from the body pose and the measured joints by the forward
//! kinematics of `uam-kinematics`. Every timestamp is UTC: the stack's
//! stamp (`CLOCK_MONOTONIC`, or sim time) plus the offset given to
//! [`SceneBuilder::new`].
//!
//! The messages are JSON written against Foxglove's published JSON Schemas
//! (copied unchanged into `schemas/`, see its README), not through the
//! `foxglove` crate: that crate brings its own `mcap` (0.26, next to the
//! workspace's 0.24), protobuf types and, by default, an async WebSocket
//! stack, for what here is a few JSON objects.
//!
//! JSON has no NaN or infinity. A non-finite input never reaches a
//! message: the transform, pose, joint field or scene entity it would
//! feed is left out, and a message that would still hold one is dropped.
//!
//! ```
//! use uam_foxglove::{SceneBuilder, channels, topics};
//!
//! let airframe = uam_config::Airframe::paper();
//! // The stack's clock read 0 at 2025-12-17 00:00:00 UTC.
//! let mut scene = SceneBuilder::new(&airframe, 1_765_929_600_000_000_000);
//! let mut out = Vec::new();
//! let mut state = uam_msgs::UamState::default();
//! state.joint_count = 4;
//! scene.on_state(&state, &mut out);
//! for o in &out {
//!     // Write `o.json` at `o.time_ns` on the channel of `o.topic`.
//!     assert!(channels().iter().any(|c| c.topic == o.topic));
//! }
//! assert!(out.iter().any(|o| o.topic == topics::TF));
//! ```

mod json;
mod scene;

use std::collections::HashMap;

use nalgebra::Vector3;
use serde_json::{Map, Value, json};
use uam_config::{Airframe, FromAirframe};
use uam_kinematics::rotation::rpy_to_matrix;
use uam_kinematics::{Frame, UamModel, arm_fk};
use uam_msgs::{Health, HopTrace, MAX_JOINTS, NodeId, ServiceState, UamState};

use json::{finite, pose_in_world, push, time, transform};
use scene::{Segment, arm_segments};

/// Schema encoding of every [`Channel`]: JSON Schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// Message encoding of every [`Out`]: JSON.
pub const MESSAGE_ENCODING: &str = "json";

/// Shortest time between two scene updates, in stamp time, ns (10 Hz).
pub const SCENE_PERIOD_NS: u64 = 100_000_000;

/// Topic names of the channels (see the crate documentation).
pub mod topics {
    /// Transforms world → body → arm base → links → EE.
    pub const TF: &str = "/tf";
    /// End-effector pose in `world`.
    pub const EE: &str = "/ee";
    /// Target pose in `world`.
    pub const TARGET: &str = "/target";
    /// Measured joint positions and velocities.
    pub const JOINTS: &str = "/joints";
    /// Vehicle, arm, gripper, target and platform geometry.
    pub const SCENE: &str = "/scene";
    /// The airframe's bounds, for plots.
    pub const LIMITS: &str = "/limits";
    /// Health changes of the services.
    pub const LOG: &str = "/log";
    /// Per-hop latencies of `trace/hops`.
    pub const LATENCY: &str = "/latency";
}

/// Frame ids of the transform tree.
pub mod frames {
    /// The world, ENU.
    pub const WORLD: &str = "world";
    /// The vehicle's body, FLU at its centroid.
    pub const BODY: &str = "body";
    /// The arm base (DH frame 0).
    pub const ARM_BASE: &str = "arm_base";
    /// The end-effector.
    pub const EE: &str = "ee";

    /// DH frame `i` of the arm, `i` from 1 (`link1`); frame 0 is [`ARM_BASE`].
    pub fn link(i: usize) -> String {
        format!("link{i}")
    }
}

const FOXGLOVE_FRAME_TRANSFORMS: &str = include_str!("../schemas/FrameTransforms.json");
const FOXGLOVE_POSE_IN_FRAME: &str = include_str!("../schemas/PoseInFrame.json");
const FOXGLOVE_JOINT_STATES: &str = include_str!("../schemas/JointStates.json");
const FOXGLOVE_SCENE_UPDATE: &str = include_str!("../schemas/SceneUpdate.json");
const FOXGLOVE_LOG: &str = include_str!("../schemas/Log.json");
const UAM_LIMITS: &str = include_str!("../schemas/uam.Limits.json");
const UAM_HOP_LATENCY: &str = include_str!("../schemas/uam.HopLatency.json");

/// One channel of the recording: its topic, schema name and JSON Schema.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    /// Topic name (`/tf`).
    pub topic: &'static str,
    /// Schema name, Foxglove's for its well-known types (`foxglove.FrameTransforms`).
    pub schema_name: &'static str,
    /// The JSON Schema, as text (encoding [`SCHEMA_ENCODING`]).
    pub schema: String,
}

/// Every channel this crate can emit, each topic once.
pub fn channels() -> Vec<Channel> {
    let c = |topic, schema_name, schema: &str| Channel {
        topic,
        schema_name,
        schema: schema.to_owned(),
    };
    vec![
        c(
            topics::TF,
            "foxglove.FrameTransforms",
            FOXGLOVE_FRAME_TRANSFORMS,
        ),
        c(topics::EE, "foxglove.PoseInFrame", FOXGLOVE_POSE_IN_FRAME),
        c(
            topics::TARGET,
            "foxglove.PoseInFrame",
            FOXGLOVE_POSE_IN_FRAME,
        ),
        c(
            topics::JOINTS,
            "foxglove.JointStates",
            FOXGLOVE_JOINT_STATES,
        ),
        c(topics::SCENE, "foxglove.SceneUpdate", FOXGLOVE_SCENE_UPDATE),
        c(topics::LIMITS, "uam.Limits", UAM_LIMITS),
        c(topics::LOG, "foxglove.Log", FOXGLOVE_LOG),
        c(topics::LATENCY, "uam.HopLatency", UAM_HOP_LATENCY),
    ]
}

/// One message to write: its channel's topic, its time and its JSON body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Out {
    /// Topic of the channel ([`topics`]).
    pub topic: &'static str,
    /// The message's timestamp, ns since the Unix epoch (UTC): a natural
    /// `log_time` and `publish_time`.
    pub time_ns: u64,
    /// The message, JSON (encoding [`MESSAGE_ENCODING`]).
    pub json: Vec<u8>,
}

/// The last health seen of a service: its state value and detail text.
type HealthSeen = (u64, String);

/// Turns the stack's messages into the messages of [`channels`].
///
/// It keeps the little state that needs: the time of the last scene update
/// (rate limit), whether the platform is drawn, and the last health of
/// each service (log on change).
#[derive(Debug, Clone)]
pub struct SceneBuilder {
    model: UamModel,
    model_ok: bool,
    joint_names: Vec<String>,
    limits: Value,
    grasp_tolerance_m: Option<f64>,
    utc_offset_ns: i128,
    segments: Vec<Segment>,
    last_scene_stamp_ns: Option<u64>,
    platform_drawn: bool,
    health: HashMap<String, HealthSeen>,
}

impl SceneBuilder {
    /// A builder for `airframe`: its arm model (`UamModel::from_airframe`),
    /// joint names, limits and body bounds. `utc_offset_ns` maps the
    /// stack's clock to UTC: `stamp_ns + utc_offset_ns` is ns since the
    /// Unix epoch, used for every timestamp; a stamp that maps before the
    /// epoch (or past `u64`) produces no message.
    pub fn new(airframe: &Airframe, utc_offset_ns: i128) -> Self {
        let model = UamModel::from_airframe(airframe);
        let model_ok = model.validate().is_ok() && model.n_joints() <= MAX_JOINTS;
        let joint_names: Vec<String> = airframe
            .arm
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| {
                if j.name.is_empty() {
                    format!("q{}", i + 1)
                } else {
                    j.name.clone()
                }
            })
            .collect();
        let joints: Vec<Value> = airframe
            .arm
            .joints
            .iter()
            .zip(&joint_names)
            .map(|(j, name)| {
                json!({
                    "name": name,
                    "position_min_rad": j.limit_rad[0],
                    "position_max_rad": j.limit_rad[1],
                    "velocity_min_radps": j.velocity_radps[0],
                    "velocity_max_radps": j.velocity_radps[1],
                })
            })
            .collect();
        let v = &airframe.body.velocity_mps;
        let limits = json!({
            "joints": joints,
            "body_velocity_min_mps": [v[0][0], v[1][0], v[2][0]],
            "body_velocity_max_mps": [v[0][1], v[1][1], v[2][1]],
            "yaw_rate_min_radps": airframe.body.yaw_rate_radps[0],
            "yaw_rate_max_radps": airframe.body.yaw_rate_radps[1],
        });
        let segments = if model_ok {
            arm_segments(&model)
        } else {
            Vec::new()
        };
        SceneBuilder {
            model,
            model_ok,
            joint_names,
            limits,
            grasp_tolerance_m: None,
            utc_offset_ns,
            segments,
            last_scene_stamp_ns: None,
            platform_drawn: false,
            health: HashMap::new(),
        }
    }

    /// Adds the mission's grasp tolerance (m) to `/limits`, for the EE-error
    /// plot. A non-finite value is ignored.
    pub fn with_grasp_tolerance(mut self, tolerance_m: f64) -> Self {
        self.grasp_tolerance_m = tolerance_m.is_finite().then_some(tolerance_m);
        self
    }

    /// The UTC time of a stack stamp, ns, if it is representable.
    fn utc_ns(&self, stamp_ns: u64) -> Option<u64> {
        u64::try_from(i128::from(stamp_ns) + self.utc_offset_ns).ok()
    }

    /// From a `state` message: `/tf` (world → body from the body pose;
    /// body → arm base → each link → EE from the measured joints),
    /// `/ee` and `/target` in `world`, `/joints`, and, at most every
    /// [`SCENE_PERIOD_NS`] of stamp, `/scene` and `/limits`.
    pub fn on_state(&mut self, s: &UamState, out: &mut Vec<Out>) {
        let Some(t) = self.utc_ns(s.header.stamp_ns) else {
            return;
        };
        let stamp = time(t);

        let transforms = self.transforms(s, &stamp);
        if !transforms.is_empty() {
            push(out, topics::TF, t, json!({ "transforms": transforms }));
        }
        if let Some(p) = pose_in_world(&stamp, s.ee_position_w_m, s.ee_rpy_rad) {
            push(out, topics::EE, t, p);
        }
        if let Some(p) = pose_in_world(&stamp, s.target_position_w_m, s.target_rpy_rad) {
            push(out, topics::TARGET, t, p);
        }
        push(out, topics::JOINTS, t, self.joints(s, &stamp));

        let due = match self.last_scene_stamp_ns {
            None => true,
            // A stamp that goes back (a new run) starts the period again.
            Some(last) => s.header.stamp_ns < last || s.header.stamp_ns - last >= SCENE_PERIOD_NS,
        };
        if due {
            self.last_scene_stamp_ns = Some(s.header.stamp_ns);
            let scene = self.scene(s, &stamp);
            push(out, topics::SCENE, t, scene);
            let mut limits = self.limits.clone();
            if let Value::Object(m) = &mut limits {
                m.insert("timestamp".into(), stamp.clone());
                if let Some(tol) = self.grasp_tolerance_m {
                    m.insert("grasp_tolerance_m".into(), json!(tol));
                }
            }
            push(out, topics::LIMITS, t, limits);
        }
    }

    /// From a `health/<service>` message: a `/log` message named `service`
    /// when the service is first seen and whenever its state or its detail
    /// text changes. Levels: starting, ok and stopping are INFO, degraded
    /// is WARNING, error (and an unknown state) is ERROR.
    pub fn on_health(&mut self, service: &str, h: &Health, out: &mut Vec<Out>) {
        let detail = h.detail.as_str();
        let seen = (h.state, detail.to_owned());
        if self.health.get(service) == Some(&seen) {
            return;
        }
        let Some(t) = self.utc_ns(h.header.stamp_ns) else {
            return;
        };
        self.health.insert(service.to_owned(), seen);
        let (level, state) = match ServiceState::try_from(h.state) {
            Ok(st) => (log_level(st), st.name().to_owned()),
            Err(_) => (LOG_ERROR, format!("unknown state {}", h.state)),
        };
        let message = if detail.is_empty() {
            state
        } else {
            format!("{state}: {detail}")
        };
        push(
            out,
            topics::LOG,
            t,
            json!({
                "timestamp": time(t),
                "level": level,
                "message": message,
                "name": service,
                "file": "",
                "line": 0,
            }),
        );
    }

    /// From a `trace/hops` message: `/latency`, the trace's per-hop
    /// processing and transport times and its end-to-end time, µs (the
    /// definitions of the run report's `latency_us` and `end_to_end_us`).
    pub fn on_hops(&mut self, h: &HopTrace, out: &mut Vec<Out>) {
        let Some(t) = self.utc_ns(h.header.stamp_ns) else {
            return;
        };
        let tr = &h.header.trace;
        let list = tr.hops();
        let Some(last) = list.last() else {
            return;
        };
        let us = |a: u64, b: u64| (i128::from(a) - i128::from(b)) as f64 / 1e3;
        let hops: Vec<Value> = list
            .iter()
            .enumerate()
            .map(|(i, hop)| {
                let mut m = Map::new();
                m.insert("node".into(), json!(node_name(hop.node_id)));
                m.insert("processing_us".into(), json!(us(hop.send_ns, hop.recv_ns)));
                if i > 0 {
                    m.insert(
                        "transport_us".into(),
                        json!(us(hop.recv_ns, list[i - 1].send_ns)),
                    );
                }
                Value::Object(m)
            })
            .collect();
        push(
            out,
            topics::LATENCY,
            t,
            json!({
                "timestamp": time(t),
                "sink": node_name(h.sink),
                "trace_id": tr.trace_id,
                "end_to_end_us": us(last.send_ns, tr.origin_ns),
                "hops": hops,
            }),
        );
    }

    /// The transforms of `/tf`; the body's only with a finite body pose,
    /// the arm's only with a finite joint state of the airframe's size.
    fn transforms(&self, s: &UamState, stamp: &Value) -> Vec<Value> {
        let mut tfs = Vec::new();
        if finite(&s.body_position_w_m) && finite(&s.body_rpy_rad) {
            tfs.push(transform(
                stamp,
                frames::WORLD,
                frames::BODY,
                &Vector3::from(s.body_position_w_m),
                &rpy_to_matrix(s.body_rpy_rad),
            ));
        }
        let n = self.model.n_joints();
        if !self.model_ok || (s.joint_count as usize) < n {
            return tfs;
        }
        let Ok(arm) = arm_fk(&self.model, &s.q_rad[..n]) else {
            return tfs;
        };
        tfs.push(transform(
            stamp,
            frames::BODY,
            frames::ARM_BASE,
            &arm.base.origin,
            &arm.base.rotation,
        ));
        let mut parent = (frames::ARM_BASE.to_owned(), arm.base);
        for (i, f) in arm.links.iter().enumerate() {
            let name = frames::link(i + 1);
            let rel = relative(&parent.1, f);
            tfs.push(transform(
                stamp,
                &parent.0,
                &name,
                &rel.origin,
                &rel.rotation,
            ));
            parent = (name, *f);
        }
        let rel = relative(&parent.1, &arm.ee);
        tfs.push(transform(
            stamp,
            &parent.0,
            frames::EE,
            &rel.origin,
            &rel.rotation,
        ));
        tfs
    }

    /// `/joints`: every valid joint of the state, with its finite fields.
    fn joints(&self, s: &UamState, stamp: &Value) -> Value {
        let count = (s.joint_count as usize).min(MAX_JOINTS);
        let joints: Vec<Value> = (0..count)
            .map(|i| {
                let mut m = Map::new();
                let name = self
                    .joint_names
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| format!("q{}", i + 1));
                m.insert("name".into(), json!(name));
                if s.q_rad[i].is_finite() {
                    m.insert("position".into(), json!(s.q_rad[i]));
                }
                if s.qdot_radps[i].is_finite() {
                    m.insert("velocity".into(), json!(s.qdot_radps[i]));
                }
                Value::Object(m)
            })
            .collect();
        json!({ "timestamp": stamp, "joints": joints })
    }
}

/// Foxglove log levels (`foxglove.LogLevel`).
const LOG_INFO: u8 = 2;
const LOG_WARNING: u8 = 3;
const LOG_ERROR: u8 = 4;

fn log_level(s: ServiceState) -> u8 {
    match s {
        ServiceState::Starting | ServiceState::Ok | ServiceState::Stopping => LOG_INFO,
        ServiceState::Degraded => LOG_WARNING,
        ServiceState::Error => LOG_ERROR,
    }
}

fn node_name(id: u64) -> String {
    match NodeId::from_u64(id) {
        Some(n) => n.name().to_owned(),
        None => format!("node {id}"),
    }
}

/// `child` expressed in `parent` (both given in a common frame).
pub(crate) fn relative(parent: &Frame, child: &Frame) -> Frame {
    let rt = parent.rotation.transpose();
    Frame {
        origin: rt * (child.origin - parent.origin),
        rotation: rt * child.rotation,
    }
}
