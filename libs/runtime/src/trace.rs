//! Trace helpers: start a trace at a source, append this process's hop.

use uam_msgs::{Hop, NodeId, Trace};

/// A new trace for a sample taken at monotonic `origin_ns` by `node` and sent at `send_ns`.
pub fn start(trace_id: u64, node: NodeId, origin_ns: u64, send_ns: u64) -> Trace {
    Trace::start(trace_id, node, origin_ns, send_ns)
}

/// The input's trace with this process's hop appended: received at
/// `recv_ns`, sent at `send_ns` (both monotonic).
pub fn forward(input: &Trace, node: NodeId, recv_ns: u64, send_ns: u64) -> Trace {
    let mut t = *input;
    t.push(Hop {
        node_id: node as u64,
        recv_ns,
        send_ns,
    });
    t
}

/// Per-hop numbers of a trace: `(node, transport_ns, processing_ns)` for
/// every hop after the first, where transport is this hop's receive minus
/// the previous hop's send, and processing is send minus receive.
pub fn hop_latencies(t: &Trace) -> impl Iterator<Item = (u64, u64, u64)> + '_ {
    t.hops().windows(2).map(|w| {
        (
            w[1].node_id,
            w[1].recv_ns.saturating_sub(w[0].send_ns),
            w[1].send_ns.saturating_sub(w[1].recv_ns),
        )
    })
}

/// End-to-end latency of a trace: last send minus the origin, ns.
pub fn end_to_end_ns(t: &Trace) -> u64 {
    t.last()
        .map_or(0, |h| h.send_ns.saturating_sub(t.origin_ns))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_appends_and_latencies_follow() {
        let t = start(1, NodeId::Simulator, 1_000, 1_100);
        let t = forward(&t, NodeId::Estimator, 1_300, 1_800);
        let t = forward(&t, NodeId::Planner, 2_000, 2_500);
        assert_eq!(t.hops().len(), 3);
        let l: Vec<_> = hop_latencies(&t).collect();
        assert_eq!(
            l,
            vec![
                (NodeId::Estimator as u64, 200, 500),
                (NodeId::Planner as u64, 200, 500)
            ]
        );
        assert_eq!(end_to_end_ns(&t), 1_500);
    }
}
