//! The pure part of `uam top`: per-topic rates and losses and per-hop
//! latencies over a sliding window, from sequence numbers and traces.

use serde_json::Value;
use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use uam_msgs::{HopTrace, NodeId};

use uam_stats::Window;

/// Rate and losses of one topic over a sliding window.
#[derive(Debug, Clone, Default)]
pub struct TopicStat {
    /// `(recv_ns, seq)` per publisher, oldest first.
    pubs: HashMap<u64, VecDeque<(u64, u64)>>,
    /// Publishers connected (last look).
    pub publishers: usize,
    /// Subscribers connected, this monitor excluded (last look).
    pub subscribers: usize,
}

impl TopicStat {
    /// Records a sample of `publisher` with sequence `seq` received at `t_ns`.
    pub fn add(&mut self, publisher: u64, seq: u64, t_ns: u64) {
        self.pubs
            .entry(publisher)
            .or_default()
            .push_back((t_ns, seq));
    }

    /// Distinct publishers whose samples arrived in the window. Unlike
    /// [`publishers`](Self::publishers), which iceoryx2's registry reports,
    /// this is what actually reached this monitor.
    pub fn heard(&self) -> usize {
        self.pubs.len()
    }

    /// Forgets samples older than `cutoff_ns`.
    pub fn prune(&mut self, cutoff_ns: u64) {
        for q in self.pubs.values_mut() {
            while q.front().is_some_and(|(t, _)| *t < cutoff_ns) {
                q.pop_front();
            }
        }
        self.pubs.retain(|_, q| !q.is_empty());
    }

    /// Messages per second over the window: per publisher, sequence numbers
    /// advanced over the time between its first and last sample (a restart,
    /// where the sequence falls, starts a new run); summed over publishers.
    /// With a single sample, 1 / window.
    pub fn rate_hz(&self, window_s: f64) -> f64 {
        let mut rate = 0.0;
        for q in self.pubs.values() {
            // The newest run of increasing sequence numbers.
            let start = q
                .iter()
                .zip(q.iter().skip(1))
                .rposition(|(a, b)| b.1 <= a.1)
                .map_or(0, |i| i + 1);
            let run: Vec<_> = q.iter().skip(start).collect();
            match (run.first(), run.last()) {
                (Some(a), Some(b)) if b.0 > a.0 && b.1 > a.1 => {
                    rate += (b.1 - a.1) as f64 / ((b.0 - a.0) as f64 * 1e-9);
                }
                (Some(_), _) => rate += 1.0 / window_s,
                _ => {}
            }
        }
        rate
    }

    /// Samples missing between consecutive ones of each publisher.
    pub fn lost(&self) -> u64 {
        self.pubs
            .values()
            .map(|q| {
                q.iter()
                    .zip(q.iter().skip(1))
                    .map(|(a, b)| b.1.saturating_sub(a.1).saturating_sub(1))
                    .sum::<u64>()
            })
            .sum()
    }
}

pub(crate) fn node_name(id: u64) -> String {
    NodeId::from_u64(id).map_or_else(|| format!("node{id}"), |n| n.name().to_string())
}

/// Hop latencies of the sinks' traces over a sliding window.
#[derive(Debug, Clone, Default)]
pub struct HopStats {
    /// Per hop name, values in µs.
    pub hops: BTreeMap<String, Window>,
    /// End to end over all sinks, µs.
    pub end_to_end: Window,
    /// End to end per sink, µs.
    pub by_sink: BTreeMap<String, Window>,
    seen: HashSet<(u64, usize, u64, u64)>,
    seen_order: VecDeque<(u64, (u64, usize, u64, u64))>,
}

impl HopStats {
    /// Adds one sink's trace received at `t_ns`.
    pub fn add(&mut self, h: &HopTrace, t_ns: u64) {
        let tr = &h.header.trace;
        let hops = tr.hops();
        for (i, hop) in hops.iter().enumerate() {
            let key = (tr.trace_id, i, hop.node_id, hop.recv_ns);
            let is_sink = i + 1 == hops.len();
            if !is_sink && !self.seen.insert(key) {
                continue;
            }
            if !is_sink {
                self.seen_order.push_back((t_ns, key));
            }
            let name = node_name(hop.node_id);
            let proc_ns = hop.send_ns.saturating_sub(hop.recv_ns);
            self.hops
                .entry(format!("{name}.processing"))
                .or_default()
                .push(t_ns, proc_ns as f64 * 1e-3);
            if i > 0 {
                let tx = hop.recv_ns.saturating_sub(hops[i - 1].send_ns);
                self.hops
                    .entry(format!("{name}.transport"))
                    .or_default()
                    .push(t_ns, tx as f64 * 1e-3);
            }
        }
        let wire = if h.wire_ns > 0 {
            h.wire_ns
        } else {
            tr.last().map_or(tr.origin_ns, |l| l.send_ns)
        };
        let e2e = wire.saturating_sub(tr.origin_ns) as f64 * 1e-3;
        self.end_to_end.push(t_ns, e2e);
        self.by_sink
            .entry(node_name(h.sink))
            .or_default()
            .push(t_ns, e2e);
    }

    /// Forgets values older than `cutoff_ns`.
    pub fn prune(&mut self, cutoff_ns: u64) {
        for w in self.hops.values_mut() {
            w.prune(cutoff_ns);
        }
        self.hops.retain(|_, w| !w.is_empty());
        self.end_to_end.prune(cutoff_ns);
        for w in self.by_sink.values_mut() {
            w.prune(cutoff_ns);
        }
        while self.seen_order.front().is_some_and(|(t, _)| *t < cutoff_ns) {
            if let Some((_, k)) = self.seen_order.pop_front() {
                self.seen.remove(&k);
            }
        }
    }

    /// `"hops"` and `"end_to_end"` of the JSON report.
    pub fn json(&self) -> (Value, Value) {
        let hops: serde_json::Map<String, Value> = self
            .hops
            .iter()
            .map(|(k, w)| (k.clone(), w.summary().json_us()))
            .collect();
        let mut e2e = self.end_to_end.summary().json_us();
        let by: serde_json::Map<String, Value> = self
            .by_sink
            .iter()
            .map(|(k, w)| (k.clone(), w.summary().json_us()))
            .collect();
        e2e["by_sink"] = Value::Object(by);
        (Value::Object(hops), e2e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uam_msgs::Hop;

    #[test]
    fn rate_and_loss_per_publisher() {
        let mut s = TopicStat::default();
        // Publisher 1 at 100 Hz with one gap; publisher 2 at 50 Hz interleaved.
        for i in 0..200u64 {
            if i != 50 {
                s.add(1, i, i * 10_000_000);
            }
        }
        for i in 0..100u64 {
            s.add(2, 1000 + i, i * 20_000_000 + 5_000_000);
        }
        assert!((s.rate_hz(2.0) - 150.0).abs() < 1.0, "{}", s.rate_hz(2.0));
        assert_eq!(s.lost(), 1);
        assert_eq!(s.heard(), 2);
        // A restarted publisher (sequence falls) starts a new run, no loss.
        let mut r = TopicStat::default();
        for i in 0..10u64 {
            r.add(7, 100 + i, i * 10_000_000);
        }
        for i in 0..10u64 {
            r.add(7, i, (20 + i) * 10_000_000);
        }
        assert_eq!(r.lost(), 0);
        assert!((r.rate_hz(2.0) - 100.0).abs() < 1.0);
        s.prune(1_000_000_000);
        assert_eq!(s.lost(), 0);
        // Publisher 2's last sample is at 1.985 s, publisher 1's at 1.99 s.
        s.prune(1_988_000_000);
        assert_eq!(s.heard(), 1);
    }

    fn trace(id: u64, sink: NodeId) -> HopTrace {
        let mut h = HopTrace::default();
        let t = &mut h.header.trace;
        t.trace_id = id;
        t.origin_ns = 1_000;
        let hop = |n: NodeId, r, s| Hop {
            node_id: n as u64,
            recv_ns: r,
            send_ns: s,
        };
        t.push(hop(NodeId::Simulator, 1_000, 2_000));
        t.push(hop(NodeId::Estimator, 5_000, 15_000));
        t.push(hop(sink, 20_000, 30_000));
        h.sink = sink as u64;
        h.wire_ns = 31_000;
        h
    }

    #[test]
    fn hops_shared_by_two_sinks_count_once() {
        let mut h = HopStats::default();
        h.add(&trace(1, NodeId::ArmDriver), 10);
        h.add(&trace(1, NodeId::MavlinkBridge), 11);
        h.add(&trace(2, NodeId::ArmDriver), 12);
        let est = h.hops["estimator.processing"].summary();
        assert_eq!(est.count, 2);
        assert_eq!(est.p50, 10.0);
        assert_eq!(h.hops["estimator.transport"].summary().p50, 3.0);
        assert_eq!(h.hops["arm-driver.processing"].summary().count, 2);
        assert_eq!(h.hops["mavlink-bridge.transport"].summary().p50, 5.0);
        assert_eq!(h.end_to_end.summary().count, 3);
        assert_eq!(h.end_to_end.summary().max, 30.0);
        let (hops, e2e) = h.json();
        assert_eq!(hops["simulator.processing"]["count"], 2);
        assert_eq!(e2e["by_sink"]["mavlink-bridge"]["count"], 1);
        h.prune(12);
        assert_eq!(h.end_to_end.summary().count, 1);
    }
}
