//! The Foxglove layout: it parses, its panels are wired up, and every
//! topic and message path it names exists in a recording.

mod common;

use std::collections::{BTreeMap, BTreeSet};

use serde_json::Value;
use uam_config::Airframe;
use uam_foxglove::{SceneBuilder, channels, topics};
use uam_msgs::{Hop, HopTrace, NodeId, Trace, UamState};

const LAYOUT: &str = include_str!("../uam.foxglove-layout.json");

macro_rules! stack_samples {
    ($($(#[$doc:meta])* $field:ident, $c:ident, $t:ty, $name:literal, $kind:ident;)*) => {
        /// The JSON form of a default message of a stack topic, as the
        /// recorder writes it.
        fn stack_sample(topic: &str) -> Option<Value> {
            match topic {
                $($name => Some(serde_json::to_value(<$t>::default()).unwrap()),)*
                t if t.starts_with("health/") => {
                    Some(serde_json::to_value(uam_msgs::Health::default()).unwrap())
                }
                _ => None,
            }
        }
    };
}
uam_msgs::for_each_topic!(stack_samples);

fn is_stack_topic(t: &str) -> bool {
    uam_msgs::topics::ALL.iter().any(|(n, _)| *n == t)
        || uam_msgs::topics::SERVICES
            .iter()
            .any(|s| uam_msgs::topics::health(s).name() == t)
}

/// Messages of this crate's channels from a short run (both sinks).
fn own_samples() -> BTreeMap<&'static str, Vec<Value>> {
    let mut b = SceneBuilder::new(&Airframe::paper(), 0).with_grasp_tolerance(0.02);
    let mut out = Vec::new();
    let mut s = UamState::default();
    s.header.stamp_ns = 1;
    s.joint_count = 4;
    b.on_state(&s, &mut out);
    for sink in [NodeId::ArmDriver, NodeId::MavlinkBridge] {
        let mut t = Trace::start(1, NodeId::Simulator, 10, 20);
        for node in [NodeId::Estimator, NodeId::Planner, sink] {
            t.push(Hop {
                node_id: node as u64,
                recv_ns: 30,
                send_ns: 40,
            });
        }
        let mut h = HopTrace::default();
        h.header.stamp_ns = 1;
        h.header.trace = t;
        h.sink = sink as u64;
        b.on_hops(&h, &mut out);
    }
    let mut m: BTreeMap<&'static str, Vec<Value>> = BTreeMap::new();
    for o in &out {
        m.entry(o.topic).or_default().push(common::validate(o));
    }
    m
}

/// One step of a Foxglove message path.
#[derive(Debug)]
enum Step {
    Field(String),
    Index(usize),
    All,
    Filter(String, Value),
}

/// Splits a message path into its topic and steps (the subset of
/// Foxglove's message-path syntax the layout uses).
fn parse_path(p: &str) -> (String, Vec<Step>) {
    let (topic, mut rest) = if let Some(q) = p.strip_prefix('"') {
        let end = q.find('"').expect("closing quote");
        (q[..end].to_owned(), &q[end + 1..])
    } else {
        let end = p
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '/'))
            .unwrap_or(p.len());
        (p[..end].to_owned(), &p[end..])
    };
    let mut steps = Vec::new();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix('.') {
            let end = r
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(r.len());
            assert!(end > 0, "empty field in {p}");
            steps.push(Step::Field(r[..end].to_owned()));
            rest = &r[end..];
        } else if let Some(r) = rest.strip_prefix('[') {
            let end = r.find(']').expect("closing ]");
            let inner = &r[..end];
            steps.push(if inner == ":" {
                Step::All
            } else {
                Step::Index(
                    inner
                        .parse()
                        .unwrap_or_else(|_| panic!("index {inner} in {p}")),
                )
            });
            rest = &r[end + 1..];
        } else if let Some(r) = rest.strip_prefix('{') {
            let end = r.find('}').expect("closing }");
            let (k, v) = r[..end].split_once("==").expect("a == filter");
            let v = if let Some(s) = v.strip_prefix('\'') {
                Value::String(s.strip_suffix('\'').expect("closing '").to_owned())
            } else {
                serde_json::from_str(v).expect("a number")
            };
            steps.push(Step::Filter(k.to_owned(), v));
            rest = &r[end + 1..];
        } else {
            panic!("cannot parse {rest:?} of {p}");
        }
    }
    (topic, steps)
}

/// The values a path selects in `messages`.
fn resolve<'a>(messages: &'a [Value], steps: &[Step]) -> Vec<&'a Value> {
    let mut cur: Vec<&Value> = messages.iter().collect();
    for s in steps {
        cur = match s {
            Step::Field(f) => cur.iter().filter_map(|v| v.get(f)).collect(),
            Step::Index(i) => cur.iter().filter_map(|v| v.get(i)).collect(),
            Step::All => cur.iter().filter_map(|v| v.as_array()).flatten().collect(),
            Step::Filter(k, want) => cur.into_iter().filter(|v| v.get(k) == Some(want)).collect(),
        };
    }
    cur
}

/// Every topic the layout names, and every plotted message path.
fn references(layout: &Value) -> (BTreeSet<String>, Vec<String>) {
    let mut topics = BTreeSet::new();
    let mut paths = Vec::new();
    for (id, cfg) in layout["configById"].as_object().unwrap() {
        if let Some(t) = cfg.get("topics").and_then(Value::as_object) {
            topics.extend(t.keys().cloned());
        }
        for k in ["topicToRender", "topicPath"] {
            if let Some(t) = cfg.get(k).and_then(Value::as_str) {
                topics.insert(parse_path(t).0);
            }
        }
        if let Some(ps) = cfg.get("paths").and_then(Value::as_array) {
            assert!(!ps.is_empty(), "{id} plots nothing");
            for p in ps {
                let v = p["value"].as_str().unwrap().to_owned();
                topics.insert(parse_path(&v).0);
                paths.push(v);
            }
        }
    }
    (topics, paths)
}

fn panel_ids(node: &Value, out: &mut Vec<String>) {
    match node {
        Value::String(s) => out.push(s.clone()),
        Value::Object(m) => {
            assert!(matches!(
                m.get("direction").and_then(Value::as_str),
                Some("row" | "column")
            ));
            panel_ids(&m["first"], out);
            panel_ids(&m["second"], out);
        }
        _ => panic!("bad layout node {node}"),
    }
}

#[test]
fn the_layout_parses_and_shows_every_panel_it_configures() {
    let layout: Value = serde_json::from_str(LAYOUT).expect("the layout is JSON");
    let mut ids = Vec::new();
    panel_ids(&layout["layout"], &mut ids);
    let shown: BTreeSet<&String> = ids.iter().collect();
    assert_eq!(shown.len(), ids.len(), "a panel twice");
    let configured: BTreeSet<&String> = layout["configById"].as_object().unwrap().keys().collect();
    assert_eq!(shown, configured);

    let three_d = &layout["configById"]["3D!uam"];
    assert_eq!(three_d["followTf"], "world");
    for t in [topics::TF, topics::SCENE, topics::EE, topics::TARGET] {
        assert_eq!(three_d["topics"][t]["visible"], true, "{t}");
    }
    assert_eq!(
        layout["configById"]["Log!uam"]["topicToRender"],
        topics::LOG
    );
}

#[test]
fn every_topic_of_the_layout_is_recorded() {
    let layout: Value = serde_json::from_str(LAYOUT).unwrap();
    let (named, _) = references(&layout);
    let own: BTreeSet<&str> = channels().iter().map(|c| c.topic).collect();
    for t in &named {
        assert!(
            own.contains(t.as_str()) || is_stack_topic(t),
            "the layout names {t}, which is neither a channel of this crate nor a stack topic"
        );
    }
    // The plots the issue asks for.
    for t in [
        "plan/status",
        "state",
        "plan/joint_velocity",
        "plan/body_velocity",
    ] {
        assert!(named.contains(t), "no plot of {t}");
    }
    assert!(
        named.contains(topics::LATENCY),
        "no plot of the hop latencies"
    );
}

#[test]
fn every_plotted_path_selects_numbers() {
    let layout: Value = serde_json::from_str(LAYOUT).unwrap();
    let (_, paths) = references(&layout);
    let own = own_samples();
    for p in &paths {
        let (topic, steps) = parse_path(p);
        let msgs = match own.get(topic.as_str()) {
            Some(m) => m.clone(),
            None => vec![stack_sample(&topic).unwrap_or_else(|| panic!("{p}: unknown topic"))],
        };
        let got = resolve(&msgs, &steps);
        assert!(!got.is_empty(), "{p} selects nothing");
        assert!(got.iter().all(|v| v.is_number()), "{p} selects {got:?}");
    }
    // The resolver can fail: a misspelt field selects nothing.
    let (t, steps) = parse_path("state.q_radians[1]");
    assert!(resolve(&[stack_sample(&t).unwrap()], &steps).is_empty());
    let (_, steps) = parse_path("/latency{sink=='nobody'}.end_to_end_us");
    assert!(resolve(&own[topics::LATENCY], &steps).is_empty());
}
