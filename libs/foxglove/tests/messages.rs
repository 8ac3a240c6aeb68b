//! The messages of `uam-foxglove` against Foxglove's schemas and against
//! the state they come from.

mod common;

use std::collections::{BTreeMap, BTreeSet};

use common::{check, on, validate};
use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde_json::{Value, json};
use uam_config::{Airframe, FromAirframe};
use uam_foxglove::{
    MESSAGE_ENCODING, Out, SCENE_PERIOD_NS, SCHEMA_ENCODING, SceneBuilder, channels, topics,
};
use uam_kinematics::rotation::rpy_to_matrix;
use uam_kinematics::{BodyPose, UamModel, ee_pose_world};
use uam_msgs::{
    Health, Hop, HopTrace, InvalidReasons, NodeId, ServiceState, Text, Trace, UamState,
};

/// 2025-12-17 00:00:00 UTC minus a stack clock that starts near zero.
const OFFSET_NS: i128 = 1_765_929_600_000_000_000;
const STAMP0_NS: u64 = 5_000_000_000;

fn builder() -> SceneBuilder {
    SceneBuilder::new(&Airframe::paper(), OFFSET_NS)
}

/// A consistent state: the EE pose by forward kinematics, as the
/// estimator computes it.
fn state(stamp_ns: u64, q: [f64; 4], body_p: [f64; 3], body_rpy: [f64; 3]) -> UamState {
    let model = UamModel::from_airframe(&Airframe::paper());
    let body = BodyPose {
        position: body_p,
        rpy: body_rpy,
    };
    let ee = ee_pose_world(&model, &body, &q).unwrap();
    let mut s = UamState::default();
    s.header.stamp_ns = stamp_ns;
    s.valid = 1;
    s.body_position_w_m = body_p;
    s.body_rpy_rad = body_rpy;
    s.joint_count = 4;
    s.q_rad[..4].copy_from_slice(&q);
    s.qdot_radps[..4].copy_from_slice(&[0.0, 0.1, -0.05, 0.02]);
    s.ee_position_w_m = [ee[0], ee[1], ee[2]];
    s.ee_rpy_rad = [ee[3], ee[4], ee[5]];
    s.target_position_w_m = [1.6, -0.4, 0.9];
    s.target_rpy_rad = [0.0, 0.0, 0.3];
    s
}

const Q: [f64; 4] = [0.2, -0.6, 0.7, -0.35];
const BODY_P: [f64; 3] = [1.2, -0.7, 1.5];
const BODY_RPY: [f64; 3] = [0.05, -0.08, 0.9];

fn health(stamp_ns: u64, st: ServiceState, detail: &str) -> Health {
    let mut h = Health::default();
    h.header.stamp_ns = stamp_ns;
    h.state = st as u64;
    h.detail = Text::new(detail);
    h
}

fn hops(stamp_ns: u64, sink: NodeId) -> HopTrace {
    let mut t = Trace::start(7, NodeId::Simulator, 1_000_000, 1_010_000);
    for (node, recv, send) in [
        (NodeId::Estimator, 1_050_000, 1_150_000),
        (NodeId::Planner, 1_200_000, 1_900_000),
        (sink, 1_950_000, 2_000_000),
    ] {
        t.push(Hop {
            node_id: node as u64,
            recv_ns: recv,
            send_ns: send,
        });
    }
    let mut h = HopTrace::default();
    h.header.stamp_ns = stamp_ns;
    h.header.trace = t;
    h.sink = sink as u64;
    h.wire_ns = 2_000_000;
    h
}

fn utc(stamp_ns: u64) -> Value {
    let t = (i128::from(stamp_ns) + OFFSET_NS) as u64;
    json!({ "sec": t / 1_000_000_000, "nsec": t % 1_000_000_000 })
}

fn iso(pose_translation: &Value, rotation: &Value) -> Isometry3<f64> {
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap();
    let t = Translation3::new(
        f(pose_translation, "x"),
        f(pose_translation, "y"),
        f(pose_translation, "z"),
    );
    let q = Quaternion::new(
        f(rotation, "w"),
        f(rotation, "x"),
        f(rotation, "y"),
        f(rotation, "z"),
    );
    assert!((q.norm() - 1.0).abs() < 1e-12, "not a unit quaternion");
    Isometry3::from_parts(t, UnitQuaternion::from_quaternion(q))
}

fn close_m(a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64) {
    assert!((a - b).abs().max() < tol, "{a} != {b}");
}

/// The transforms of one `/tf` message by child frame: (parent, transform).
fn tf_by_child(tf: &Value) -> BTreeMap<String, (String, Isometry3<f64>)> {
    tf["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["child_frame_id"].as_str().unwrap().to_owned(),
                (
                    t["parent_frame_id"].as_str().unwrap().to_owned(),
                    iso(&t["translation"], &t["rotation"]),
                ),
            )
        })
        .collect()
}

/// `frame` in `world`, composing the transforms from `world` down.
fn compose_to_world(
    tfs: &BTreeMap<String, (String, Isometry3<f64>)>,
    frame: &str,
) -> Isometry3<f64> {
    let mut chain = Vec::new();
    let mut f = frame.to_owned();
    while f != "world" {
        let (parent, t) = tfs.get(&f).unwrap_or_else(|| panic!("no transform to {f}"));
        chain.push(*t);
        f = parent.clone();
        assert!(chain.len() < 20, "a cycle in /tf");
    }
    chain
        .iter()
        .rev()
        .fold(Isometry3::identity(), |acc, t| acc * t)
}

#[test]
fn channels_carry_foxglove_schemas_and_names() {
    assert_eq!(SCHEMA_ENCODING, "jsonschema");
    assert_eq!(MESSAGE_ENCODING, "json");
    let ch = channels();
    let names: BTreeMap<&str, &str> = ch.iter().map(|c| (c.topic, c.schema_name)).collect();
    assert_eq!(names.len(), ch.len(), "a topic twice");
    for (topic, name) in [
        ("/tf", "foxglove.FrameTransforms"),
        ("/ee", "foxglove.PoseInFrame"),
        ("/target", "foxglove.PoseInFrame"),
        ("/joints", "foxglove.JointStates"),
        ("/scene", "foxglove.SceneUpdate"),
        ("/log", "foxglove.Log"),
        ("/limits", "uam.Limits"),
        ("/latency", "uam.HopLatency"),
    ] {
        assert_eq!(names.get(topic), Some(&name), "{topic}");
    }
    assert_eq!(ch.len(), 8);
    for c in &ch {
        let s: Value = serde_json::from_str(&c.schema).expect("schema is JSON");
        assert_eq!(s["title"], json!(c.schema_name), "{}", c.topic);
        assert_eq!(s["type"], json!("object"));
        assert!(s["required"].as_array().is_some_and(|r| !r.is_empty()));
        // Every keyword anywhere in the schema is one the checker knows,
        // also in parts that the emitted messages leave empty.
        assert_keywords_known(&s, c.topic);
    }
}

fn assert_keywords_known(s: &Value, at: &str) {
    let Some(m) = s.as_object() else { return };
    let empty = json!({});
    // A schema holding only known keywords passes the checker on a value
    // that satisfies no type: the error must then be about the type.
    for (k, v) in m {
        match k.as_str() {
            "properties" => {
                for (p, ps) in v.as_object().unwrap() {
                    assert_keywords_known(ps, &format!("{at}.{p}"));
                }
            }
            "items" => assert_keywords_known(v, &format!("{at}[]")),
            "oneOf" => {
                for o in v.as_array().unwrap() {
                    assert_keywords_known(o, at);
                }
            }
            _ => {
                let one = json!({ k: v.clone() });
                if let Err(e) = check(&empty, &one, at) {
                    assert!(!e.contains("not supported"), "{e}");
                }
            }
        }
    }
}

#[test]
fn the_checker_rejects_what_the_schemas_forbid() {
    let schema: Value = serde_json::from_str(&common::channel("/log").schema).unwrap();
    let good = json!({
        "timestamp": {"sec": 1, "nsec": 2}, "level": 3, "message": "m",
        "name": "n", "file": "", "line": 0
    });
    check(&good, &schema, "log").unwrap();
    let bad = |f: &dyn Fn(&mut Value)| {
        let mut v = good.clone();
        f(&mut v);
        check(&v, &schema, "log").unwrap_err()
    };
    assert!(
        bad(&|v| {
            v.as_object_mut().unwrap().remove("file");
        })
        .contains("missing required file")
    );
    assert!(bad(&|v| v["timestamp"]["nsec"] = json!(1_000_000_000)).contains("above maximum"));
    assert!(bad(&|v| v["timestamp"]["sec"] = json!(-1)).contains("below minimum"));
    assert!(bad(&|v| v["line"] = json!(1.5)).contains("type integer"));
    assert!(bad(&|v| v["level"] = json!(7)).contains("oneOf"));
    assert!(bad(&|v| v["message"] = Value::Null).contains("type string"));
    assert!(bad(&|v| v["levle"] = json!(1)).contains("not in the schema"));
}

/// A run: states at 120 Hz with the arm moving, the gripper closing, the
/// target going stale; health changes; hop traces of both sinks.
fn run() -> Vec<Out> {
    let mut b = builder().with_grasp_tolerance(0.02);
    let mut out = Vec::new();
    for k in 0..60u64 {
        let x = k as f64 * 0.01;
        let mut s = state(
            STAMP0_NS + k * 8_333_333,
            [0.0, -0.6 + x, 0.7 - x, -0.35 + 0.5 * x],
            [1.2 + x, -0.7, 1.5],
            [0.05, -0.08, 0.9 + x],
        );
        s.gripper_closed = u64::from(k >= 40);
        if (20..30).contains(&k) {
            s.invalid_reasons = InvalidReasons::TARGET_STALE.bits();
        }
        b.on_state(&s, &mut out);
        if k % 10 == 0 {
            let st = if k == 30 {
                ServiceState::Degraded
            } else {
                ServiceState::Ok
            };
            b.on_health("planner", &health(s.header.stamp_ns, st, "x"), &mut out);
            b.on_hops(&hops(s.header.stamp_ns, NodeId::ArmDriver), &mut out);
            b.on_hops(&hops(s.header.stamp_ns, NodeId::MavlinkBridge), &mut out);
        }
    }
    out
}

#[test]
fn every_message_validates_and_every_channel_is_used() {
    let out = run();
    let mut seen = BTreeSet::new();
    for o in &out {
        validate(o);
        seen.insert(o.topic);
    }
    let all: BTreeSet<&str> = channels().iter().map(|c| c.topic).collect();
    assert_eq!(seen, all);
    // The scene's entities: vehicle, mount, the four links, gripper, target, platform.
    let scene = on(&out, topics::SCENE);
    let ids: BTreeSet<String> = scene[0]["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap().to_owned())
        .collect();
    let want: BTreeSet<String> = [
        "vehicle", "mount", "link1", "link2", "link3", "link4", "gripper", "target", "platform",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    assert_eq!(ids, want);
}

#[test]
fn the_tf_chain_reproduces_the_state_ee_pose() {
    let s = state(STAMP0_NS, Q, BODY_P, BODY_RPY);
    let mut out = Vec::new();
    builder().on_state(&s, &mut out);
    let tf = on(&out, topics::TF);
    assert_eq!(tf.len(), 1);
    let tfs = tf_by_child(&tf[0]);
    let children: BTreeSet<&str> = tfs.keys().map(String::as_str).collect();
    let want: BTreeSet<&str> = ["body", "arm_base", "link1", "link2", "link3", "link4", "ee"]
        .into_iter()
        .collect();
    assert_eq!(children, want);
    assert_eq!(tfs["body"].0, "world");
    assert_eq!(tfs["arm_base"].0, "body");
    assert_eq!(tfs["link1"].0, "arm_base");
    assert_eq!(tfs["link4"].0, "link3");
    assert_eq!(tfs["ee"].0, "link4");
    for t in tf[0]["transforms"].as_array().unwrap() {
        assert_eq!(t["timestamp"], utc(STAMP0_NS));
    }
    let ee = compose_to_world(&tfs, "ee");
    let p = ee.translation.vector;
    for i in 0..3 {
        assert!(
            (p[i] - s.ee_position_w_m[i]).abs() < 1e-9,
            "{p} != {:?}",
            s.ee_position_w_m
        );
    }
    close_m(
        ee.rotation.to_rotation_matrix().matrix(),
        &rpy_to_matrix(s.ee_rpy_rad),
        1e-9,
    );
    // The arm really moves the EE: with q = 0 it is elsewhere.
    let s0 = state(STAMP0_NS, [0.0; 4], BODY_P, BODY_RPY);
    assert!((Vector3::from(s0.ee_position_w_m) - p).norm() > 0.05);
    // The body transform is the body pose.
    let body = compose_to_world(&tfs, "body");
    assert!((body.translation.vector - Vector3::from(BODY_P)).norm() < 1e-12);
    close_m(
        body.rotation.to_rotation_matrix().matrix(),
        &rpy_to_matrix(BODY_RPY),
        1e-12,
    );
}

#[test]
fn ee_and_target_poses_are_the_states() {
    let s = state(STAMP0_NS + 17, Q, BODY_P, BODY_RPY);
    let mut out = Vec::new();
    builder().on_state(&s, &mut out);
    for (topic, p, rpy) in [
        (topics::EE, s.ee_position_w_m, s.ee_rpy_rad),
        (topics::TARGET, s.target_position_w_m, s.target_rpy_rad),
    ] {
        let m = on(&out, topic);
        assert_eq!(m.len(), 1, "{topic}");
        assert_eq!(m[0]["frame_id"], "world");
        assert_eq!(m[0]["timestamp"], utc(STAMP0_NS + 17));
        let pose = iso(&m[0]["pose"]["position"], &m[0]["pose"]["orientation"]);
        assert!(
            (pose.translation.vector - Vector3::from(p)).norm() < 1e-12,
            "{topic}"
        );
        close_m(
            pose.rotation.to_rotation_matrix().matrix(),
            &rpy_to_matrix(rpy),
            1e-12,
        );
    }
    for o in &out {
        let t = (i128::from(STAMP0_NS + 17) + OFFSET_NS) as u64;
        assert_eq!(o.time_ns, t, "{}", o.topic);
    }
}

#[test]
fn joints_carry_the_airframe_names_and_the_measured_values() {
    let s = state(STAMP0_NS, Q, BODY_P, BODY_RPY);
    let mut out = Vec::new();
    builder().on_state(&s, &mut out);
    let j = &on(&out, topics::JOINTS)[0]["joints"];
    let j = j.as_array().unwrap();
    assert_eq!(j.len(), 4);
    for (i, x) in j.iter().enumerate() {
        assert_eq!(x["name"], json!(format!("q{}", i + 1)));
        assert_eq!(x["position"], json!(s.q_rad[i]));
        assert_eq!(x["velocity"], json!(s.qdot_radps[i]));
    }
}

#[test]
fn limits_carry_the_airframe_bounds_and_the_grasp_tolerance() {
    let a = Airframe::paper();
    let s = state(STAMP0_NS, Q, BODY_P, BODY_RPY);
    let mut out = Vec::new();
    builder().on_state(&s, &mut out);
    let l = &on(&out, topics::LIMITS)[0];
    assert!(l.get("grasp_tolerance_m").is_none());
    for (i, j) in a.arm.joints.iter().enumerate() {
        assert_eq!(l["joints"][i]["position_min_rad"], json!(j.limit_rad[0]));
        assert_eq!(l["joints"][i]["position_max_rad"], json!(j.limit_rad[1]));
        assert_eq!(
            l["joints"][i]["velocity_min_radps"],
            json!(j.velocity_radps[0])
        );
        assert_eq!(
            l["joints"][i]["velocity_max_radps"],
            json!(j.velocity_radps[1])
        );
    }
    assert_eq!(
        l["body_velocity_max_mps"][2],
        json!(a.body.velocity_mps[2][1])
    );
    assert_eq!(l["yaw_rate_min_radps"], json!(a.body.yaw_rate_radps[0]));
    let mut out = Vec::new();
    SceneBuilder::new(&a, OFFSET_NS)
        .with_grasp_tolerance(0.02)
        .on_state(&s, &mut out);
    assert_eq!(
        on(&out, topics::LIMITS)[0]["grasp_tolerance_m"],
        json!(0.02)
    );
}

#[test]
fn log_is_written_only_on_a_change() {
    let mut b = builder();
    let mut out = Vec::new();
    let t = STAMP0_NS;
    for k in 0..5 {
        b.on_health("estimator", &health(t + k, ServiceState::Ok, ""), &mut out);
    }
    assert_eq!(out.len(), 1, "the first health only");
    b.on_health("planner", &health(t + 5, ServiceState::Ok, ""), &mut out);
    assert_eq!(out.len(), 2, "another service is logged on its own");
    b.on_health(
        "estimator",
        &health(t + 6, ServiceState::Degraded, "body stale"),
        &mut out,
    );
    b.on_health(
        "estimator",
        &health(t + 7, ServiceState::Degraded, "body stale"),
        &mut out,
    );
    b.on_health(
        "estimator",
        &health(t + 8, ServiceState::Degraded, "body outlier"),
        &mut out,
    );
    b.on_health(
        "estimator",
        &health(t + 9, ServiceState::Error, "body outlier"),
        &mut out,
    );
    b.on_health("estimator", &health(t + 10, ServiceState::Ok, ""), &mut out);
    let mut unknown = health(t + 11, ServiceState::Ok, "");
    unknown.state = 42;
    b.on_health("estimator", &unknown, &mut out);
    b.on_health("estimator", &unknown, &mut out);
    let logs = on(&out, topics::LOG);
    let got: Vec<(String, u64, String)> = logs
        .iter()
        .map(|l| {
            (
                l["name"].as_str().unwrap().to_owned(),
                l["level"].as_u64().unwrap(),
                l["message"].as_str().unwrap().to_owned(),
            )
        })
        .collect();
    let want = [
        ("estimator", 2, "ok"),
        ("planner", 2, "ok"),
        ("estimator", 3, "degraded: body stale"),
        ("estimator", 3, "degraded: body outlier"),
        ("estimator", 4, "error: body outlier"),
        ("estimator", 2, "ok"),
        ("estimator", 4, "unknown state 42"),
    ];
    let want: Vec<(String, u64, String)> = want
        .iter()
        .map(|(n, l, m)| (n.to_string(), *l, m.to_string()))
        .collect();
    assert_eq!(got, want);
    assert_eq!(logs[2]["timestamp"], utc(t + 6));
}

#[test]
fn the_scene_is_rate_limited_by_stamp_and_tf_is_not() {
    let mut b = builder();
    let mut out = Vec::new();
    let period = 1_000_000_000 / 120;
    let n = 360u64; // 3 s at 120 Hz
    for k in 0..n {
        b.on_state(
            &state(STAMP0_NS + k * period, Q, BODY_P, BODY_RPY),
            &mut out,
        );
    }
    assert_eq!(on(&out, topics::TF).len(), n as usize);
    let stamps: Vec<u64> = out
        .iter()
        .filter(|o| o.topic == topics::SCENE)
        .map(|o| o.time_ns)
        .collect();
    assert_eq!(on(&out, topics::LIMITS).len(), stamps.len());
    assert_eq!(stamps[0], (i128::from(STAMP0_NS) + OFFSET_NS) as u64);
    for w in stamps.windows(2) {
        let gap = w[1] - w[0];
        assert!(gap >= SCENE_PERIOD_NS, "scene {gap} ns after the last");
        assert!(
            gap < SCENE_PERIOD_NS + period,
            "scene {gap} ns after the last"
        );
    }
    // 3 s at one scene per 13 states (12 periods are 1 ns short of 100 ms).
    assert_eq!(stamps.len(), n.div_ceil(13) as usize);
    // A stamp that goes back (a new run) draws the scene at once.
    let before = stamps.len();
    out.clear();
    b.on_state(&state(STAMP0_NS, Q, BODY_P, BODY_RPY), &mut out);
    assert_eq!(on(&out, topics::SCENE).len(), 1);
    assert!(before > 0);
}

#[test]
fn the_platform_is_deleted_while_the_gripper_holds_the_target() {
    let mut b = builder();
    let mut s = state(STAMP0_NS, Q, BODY_P, BODY_RPY);
    let ids = |scene: &Value, key: &str| -> Vec<String> {
        scene[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["id"].as_str().unwrap().to_owned())
            .collect()
    };
    let colour = |scene: &Value| -> Value {
        let g = scene["entities"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["id"] == "gripper")
            .unwrap();
        g["spheres"][0]["color"].clone()
    };
    let mut out = Vec::new();
    b.on_state(&s, &mut out);
    let open = on(&out, topics::SCENE).remove(0);
    assert!(ids(&open, "entities").contains(&"platform".to_owned()));
    assert!(ids(&open, "deletions").is_empty());
    s.gripper_closed = 1;
    s.header.stamp_ns += SCENE_PERIOD_NS;
    out.clear();
    b.on_state(&s, &mut out);
    let closed = on(&out, topics::SCENE).remove(0);
    assert!(!ids(&closed, "entities").contains(&"platform".to_owned()));
    assert_eq!(ids(&closed, "deletions"), ["platform"]);
    assert_ne!(
        colour(&open),
        colour(&closed),
        "the gripper's colour shows its state"
    );
    // Deleted once, not on every update.
    s.header.stamp_ns += SCENE_PERIOD_NS;
    out.clear();
    b.on_state(&s, &mut out);
    assert!(ids(&on(&out, topics::SCENE)[0], "deletions").is_empty());
}

#[test]
fn non_finite_inputs_never_reach_a_message() {
    let mut b = builder();
    let base = state(STAMP0_NS, Q, BODY_P, BODY_RPY);
    let mut out = Vec::new();
    let mut k = 0;
    let mut feed = |f: &dyn Fn(&mut UamState), out: &mut Vec<Out>| {
        let mut s = base;
        k += 1;
        s.header.stamp_ns += k * SCENE_PERIOD_NS;
        f(&mut s);
        out.clear();
        b.on_state(&s, out);
        for o in out.iter() {
            validate(o);
            let text = std::str::from_utf8(&o.json).unwrap();
            assert!(!text.contains("null") && !text.contains("NaN") && !text.contains("inf"));
        }
    };

    // Body position: no world → body, the arm's transforms stay.
    feed(&|s| s.body_position_w_m[1] = f64::NAN, &mut out);
    let tfs = tf_by_child(&on(&out, topics::TF)[0]);
    assert!(!tfs.contains_key("body") && tfs.contains_key("ee"));

    // A joint: no arm transforms, the joint without its position.
    feed(&|s| s.q_rad[2] = f64::INFINITY, &mut out);
    let tfs = tf_by_child(&on(&out, topics::TF)[0]);
    assert_eq!(tfs.keys().collect::<Vec<_>>(), ["body"]);
    let j = &on(&out, topics::JOINTS)[0]["joints"];
    assert!(j[2].get("position").is_none() && j[1].get("position").is_some());

    // Body and joints both: no /tf at all.
    feed(
        &|s| {
            s.body_rpy_rad[0] = f64::NAN;
            s.q_rad[0] = f64::NAN;
        },
        &mut out,
    );
    assert!(on(&out, topics::TF).is_empty());

    // The target: no /target, no target or platform entity.
    feed(&|s| s.target_position_w_m[0] = f64::NEG_INFINITY, &mut out);
    assert!(on(&out, topics::TARGET).is_empty());
    let scene = &on(&out, topics::SCENE)[0];
    for e in scene["entities"].as_array().unwrap() {
        assert!(e["id"] != "target" && e["id"] != "platform");
    }
    // The EE's attitude: no /ee.
    feed(&|s| s.ee_rpy_rad[2] = f64::NAN, &mut out);
    assert!(on(&out, topics::EE).is_empty());
    assert_eq!(on(&out, topics::TARGET).len(), 1);
    // A joint velocity: the joint without its velocity.
    feed(&|s| s.qdot_radps[3] = f64::NAN, &mut out);
    let j = &on(&out, topics::JOINTS)[0]["joints"];
    assert!(j[3].get("velocity").is_none() && j[3].get("position").is_some());
}

#[test]
fn fewer_joints_than_the_airframe_has_give_no_arm_transforms() {
    let mut s = state(STAMP0_NS, Q, BODY_P, BODY_RPY);
    s.joint_count = 3;
    let mut out = Vec::new();
    builder().on_state(&s, &mut out);
    let tfs = tf_by_child(&on(&out, topics::TF)[0]);
    assert_eq!(tfs.keys().collect::<Vec<_>>(), ["body"]);
    assert_eq!(
        on(&out, topics::JOINTS)[0]["joints"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
}

#[test]
fn stamps_before_the_epoch_give_no_message() {
    let mut b = SceneBuilder::new(&Airframe::paper(), -(i128::from(STAMP0_NS)) - 1);
    let mut out = Vec::new();
    b.on_state(&state(STAMP0_NS, Q, BODY_P, BODY_RPY), &mut out);
    b.on_health(
        "planner",
        &health(STAMP0_NS, ServiceState::Ok, ""),
        &mut out,
    );
    b.on_hops(&hops(STAMP0_NS, NodeId::ArmDriver), &mut out);
    assert!(out.is_empty());
    // One ns later maps to the epoch itself.
    b.on_state(&state(STAMP0_NS + 1, Q, BODY_P, BODY_RPY), &mut out);
    assert!(!out.is_empty());
    assert_eq!(
        on(&out, topics::TF)[0]["transforms"][0]["timestamp"],
        json!({"sec": 0, "nsec": 0})
    );
    // The health of before is logged once its stamp maps.
    b.on_health(
        "planner",
        &health(STAMP0_NS + 1, ServiceState::Ok, ""),
        &mut out,
    );
    assert_eq!(on(&out, topics::LOG).len(), 1);
}

#[test]
fn latency_follows_the_trace() {
    let mut out = Vec::new();
    builder().on_hops(&hops(STAMP0_NS, NodeId::MavlinkBridge), &mut out);
    let l = &on(&out, topics::LATENCY)[0];
    assert_eq!(l["sink"], "mavlink-bridge");
    assert_eq!(l["trace_id"], 7);
    assert_eq!(l["end_to_end_us"], json!(1000.0));
    let h = l["hops"].as_array().unwrap();
    let nodes: Vec<&str> = h.iter().map(|x| x["node"].as_str().unwrap()).collect();
    assert_eq!(
        nodes,
        ["simulator", "estimator", "planner", "mavlink-bridge"]
    );
    assert_eq!(h[0]["processing_us"], json!(10.0));
    assert!(h[0].get("transport_us").is_none());
    assert_eq!(h[1]["transport_us"], json!(40.0));
    assert_eq!(h[2]["processing_us"], json!(700.0));
    assert_eq!(h[3]["transport_us"], json!(50.0));
    // A trace without hops gives nothing.
    out.clear();
    builder().on_hops(&HopTrace::default(), &mut out);
    assert!(out.is_empty());
}
