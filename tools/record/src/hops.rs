//! Hop traces: the `hops.jsonl` file and Chrome trace events (open in Perfetto or chrome://tracing)
//! of the hops of the stack's traces.
//!
//! `hops.jsonl`: one [`HopTrace`] per line, in its serde JSON form (what
//! [`hop_line`] writes): `{"header": {"seq", "stamp_ns", "trace":
//! {"origin_ns", "trace_id", "hop_count", "hops": [{"node_id", "recv_ns",
//! "send_ns"}, ...]}}, "sink", "wire_ns", "ref_seq"}`. Times are
//! `CLOCK_MONOTONIC` ns. `hops` may list only the valid hops (up to
//! `MAX_HOPS`); blank lines are skipped; a malformed line is an error that
//! names its line number.
//!
//! The trace-event file ([`chrome_trace`]): one process "uam stack", one
//! track (thread) per node; one complete event (`"ph": "X"`) per hop's
//! processing span (receive to send; a hop that two sinks share appears
//! once); and one flow arrow per hop, an `"s"` event inside the previous
//! hop's span and an `"f"` event (`"bp": "e"`) inside this hop's span with
//! the same id, unique per (trace id, hop index, node). `ts` and `dur`
//! are µs, as the trace-event format defines them (the hops' ns divided
//! by 1000, fractions kept); the file sets no `displayTimeUnit`.

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use std::collections::{BTreeSet, HashMap};
use std::path::Path;
use uam_msgs::{Header, Hop, HopTrace, MAX_HOPS, NodeId, Trace};

fn node_name(id: u64) -> String {
    NodeId::from_u64(id).map_or_else(|| format!("node{id}"), |n| n.name().to_string())
}

fn us(ns: u64) -> f64 {
    ns as f64 * 1e-3
}

/// The midpoint of a span in µs (flow events bind to the span that encloses them).
fn mid_us(h: &Hop) -> f64 {
    us(h.recv_ns) + us(h.send_ns.saturating_sub(h.recv_ns)) * 0.5
}

/// Chrome trace-event JSON of `hops` (see the module doc).
pub fn chrome_trace(hops: &[HopTrace]) -> Value {
    let mut events = Vec::new();
    let mut nodes = BTreeSet::new();
    let mut spans = std::collections::HashSet::new();
    let mut flow_ids: HashMap<(u64, usize, u64), u64> = HashMap::new();
    for h in hops {
        let tr = &h.header.trace;
        let list = tr.hops();
        for (i, hop) in list.iter().enumerate() {
            nodes.insert(hop.node_id);
            if spans.insert((tr.trace_id, i, hop.node_id, hop.recv_ns)) {
                events.push(json!({
                    "name": node_name(hop.node_id), "cat": "hop", "ph": "X",
                    "ts": us(hop.recv_ns),
                    "dur": us(hop.send_ns.saturating_sub(hop.recv_ns)).max(0.001),
                    "pid": 1, "tid": hop.node_id,
                    "args": {"trace_id": tr.trace_id, "hop": i, "seq": h.header.seq},
                }));
            }
            if i == 0 {
                continue;
            }
            let key = (tr.trace_id, i, hop.node_id);
            if flow_ids.contains_key(&key) {
                continue;
            }
            let id = flow_ids.len() as u64 + 1;
            flow_ids.insert(key, id);
            let prev = &list[i - 1];
            let name = format!("{}->{}", node_name(prev.node_id), node_name(hop.node_id));
            events.push(json!({
                "name": name, "cat": "flow", "ph": "s", "id": id,
                "ts": mid_us(prev), "pid": 1, "tid": prev.node_id,
            }));
            events.push(json!({
                "name": name, "cat": "flow", "ph": "f", "bp": "e", "id": id,
                "ts": mid_us(hop), "pid": 1, "tid": hop.node_id,
            }));
        }
    }
    let mut all = vec![json!({"name": "process_name", "ph": "M", "pid": 1,
                              "args": {"name": "uam stack"}})];
    for n in nodes {
        all.push(json!({"name": "thread_name", "ph": "M", "pid": 1, "tid": n,
                        "args": {"name": node_name(n)}}));
        all.push(
            json!({"name": "thread_sort_index", "ph": "M", "pid": 1, "tid": n,
                        "args": {"sort_index": n}}),
        );
    }
    all.extend(events);
    // No `displayTimeUnit`: it only picks the viewer's display unit, and
    // older Perfetto versions read every `ts` as ns when it says "ns".
    json!({"traceEvents": all})
}

/// One `hops.jsonl` line for `h` (no newline).
pub fn hop_line(h: &HopTrace) -> String {
    serde_json::to_string(h).unwrap_or_default()
}

#[derive(serde::Deserialize)]
struct TraceLine {
    origin_ns: u64,
    trace_id: u64,
    hop_count: u64,
    hops: Vec<Hop>,
}
#[derive(serde::Deserialize)]
struct HeaderLine {
    seq: u64,
    stamp_ns: u64,
    trace: TraceLine,
}
#[derive(serde::Deserialize)]
struct HopTraceLine {
    header: HeaderLine,
    sink: u64,
    wire_ns: u64,
    ref_seq: u64,
}

/// Parses one `hops.jsonl` line.
pub fn parse_hop_line(line: &str) -> Result<HopTrace> {
    let l: HopTraceLine = serde_json::from_str(line)?;
    let count = (l.header.trace.hop_count as usize).min(l.header.trace.hops.len());
    if count > MAX_HOPS {
        bail!("{count} hops, at most {MAX_HOPS}");
    }
    let mut hops = [Hop::default(); MAX_HOPS];
    hops[..count].copy_from_slice(&l.header.trace.hops[..count]);
    Ok(HopTrace {
        header: Header {
            seq: l.header.seq,
            stamp_ns: l.header.stamp_ns,
            trace: Trace {
                origin_ns: l.header.trace.origin_ns,
                trace_id: l.header.trace.trace_id,
                hop_count: count as u64,
                hops,
            },
        },
        sink: l.sink,
        wire_ns: l.wire_ns,
        ref_seq: l.ref_seq,
    })
}

/// Reads a `hops.jsonl` file.
pub fn read_hops_jsonl(path: &Path) -> Result<Vec<HopTrace>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| parse_hop_line(l).with_context(|| format!("{}:{}", path.display(), i + 1)))
        .collect()
}

/// Writes the Chrome trace events of `hops` to `path`; returns the number
/// of events written.
pub fn write_trace(path: &Path, hops: &[HopTrace]) -> Result<usize> {
    let v = chrome_trace(hops);
    std::fs::write(path, serde_json::to_vec(&v)?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(v["traceEvents"].as_array().map_or(0, Vec::len))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(id: u64, sink: NodeId, base: u64) -> HopTrace {
        let mut h = HopTrace::default();
        let t = &mut h.header.trace;
        t.trace_id = id;
        t.origin_ns = base;
        let hop = |n: NodeId, r: u64, s: u64| Hop {
            node_id: n as u64,
            recv_ns: base + r,
            send_ns: base + s,
        };
        t.push(hop(NodeId::Simulator, 0, 1_000));
        t.push(hop(NodeId::Estimator, 3_000, 9_000));
        t.push(hop(NodeId::Planner, 10_000, 60_000));
        t.push(hop(sink, 62_000, 70_000));
        h.sink = sink as u64;
        h.wire_ns = base + 70_000;
        h
    }

    #[test]
    fn flows_pair_up_and_bind_inside_spans() {
        let hops = vec![
            trace(7, NodeId::ArmDriver, 1_000_000),
            trace(7, NodeId::MavlinkBridge, 1_000_000),
            trace(8, NodeId::ArmDriver, 11_000_000),
        ];
        let v = chrome_trace(&hops);
        let ev = v["traceEvents"].as_array().unwrap();
        let spans: Vec<&Value> = ev.iter().filter(|e| e["ph"] == "X").collect();
        // Trace 7: 4 shared-prefix spans... simulator, estimator, planner once, two sinks.
        assert_eq!(spans.len(), 5 + 4);
        let mut starts = HashMap::new();
        let mut ends = HashMap::new();
        for e in ev {
            match e["ph"].as_str().unwrap() {
                "s" => assert!(starts.insert(e["id"].as_u64().unwrap(), e).is_none()),
                "f" => assert!(ends.insert(e["id"].as_u64().unwrap(), e).is_none()),
                _ => {}
            }
        }
        // Flows: trace 7 has 3 + 1 (second sink), trace 8 has 3.
        assert_eq!(starts.len(), 7);
        assert_eq!(
            starts.keys().collect::<BTreeSet<_>>(),
            ends.keys().collect::<BTreeSet<_>>()
        );
        let inside = |e: &Value| {
            let (ts, tid) = (e["ts"].as_f64().unwrap(), &e["tid"]);
            spans.iter().any(|s| {
                let t0 = s["ts"].as_f64().unwrap();
                let d = s["dur"].as_f64().unwrap();
                &s["tid"] == tid && t0 <= ts && ts <= t0 + d
            })
        };
        for (id, s) in &starts {
            let f = ends[id];
            assert!(inside(s) && inside(f), "flow {id} does not bind");
            assert!(s["ts"].as_f64().unwrap() < f["ts"].as_f64().unwrap());
            assert_eq!(f["bp"], "e");
            assert_eq!(s["name"], f["name"]);
        }
        let names: BTreeSet<&str> = ev
            .iter()
            .filter(|e| e["name"] == "thread_name")
            .map(|e| e["args"]["name"].as_str().unwrap())
            .collect();
        assert!(names.contains("planner") && names.contains("mavlink-bridge"));
    }

    #[test]
    fn times_are_microseconds_and_no_display_unit_is_set() {
        let v = chrome_trace(&[trace(7, NodeId::ArmDriver, 1_000_000)]);
        let obj = v.as_object().unwrap();
        assert_eq!(obj.keys().collect::<Vec<_>>(), ["traceEvents"]);
        let ev = v["traceEvents"].as_array().unwrap();
        let planner = ev
            .iter()
            .find(|e| e["ph"] == "X" && e["name"] == "planner")
            .unwrap();
        // The planner's hop: received at 1 010 000 ns, sent 50 000 ns later.
        assert_eq!(planner["ts"].as_f64().unwrap(), 1010.0);
        assert_eq!(planner["dur"].as_f64().unwrap(), 50.0);
        let flow_end = ev
            .iter()
            .find(|e| e["ph"] == "f" && e["tid"] == NodeId::Planner as u64)
            .unwrap();
        assert_eq!(flow_end["ts"].as_f64().unwrap(), 1035.0);
    }

    #[test]
    fn jsonl_round_trip_and_errors() {
        let h = trace(3, NodeId::ArmDriver, 500);
        let back = parse_hop_line(&hop_line(&h)).unwrap();
        assert_eq!(back, h);
        // Only the valid hops listed.
        let short = r#"{"header": {"seq": 1, "stamp_ns": 2, "trace": {"origin_ns": 5,
            "trace_id": 9, "hop_count": 1, "hops": [{"node_id": 2, "recv_ns": 5, "send_ns": 6}]}},
            "sink": 5, "wire_ns": 7, "ref_seq": 0}"#
            .replace('\n', " ");
        let s = parse_hop_line(&short).unwrap();
        assert_eq!(s.header.trace.hops().len(), 1);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("hops.jsonl");
        std::fs::write(&p, format!("{}\n\n{short}\nnot json\n", hop_line(&h))).unwrap();
        let e = read_hops_jsonl(&p).unwrap_err();
        assert!(format!("{e:#}").contains("hops.jsonl:4"), "{e:#}");
    }
}
