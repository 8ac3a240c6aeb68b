//! The common header and the per-hop latency trace.

use iceoryx2::prelude::ZeroCopySend;

/// Largest number of hops a [`Trace`] records.
pub const MAX_HOPS: usize = 8;

crate::wire_enum! {
    /// Who handled a message: the `node_id` of a [`Hop`] and of a [`crate::Health`].
    pub enum NodeId {
        /// Nobody (an empty hop).
        None = 0 => "none",
        /// A motion-capture bridge (the origin of a sample on the vehicle).
        Mocap = 1 => "mocap",
        /// The loopback simulator (the origin of a sample in SITL).
        Simulator = 2 => "simulator",
        /// `uam-estimator`.
        Estimator = 3 => "estimator",
        /// `uam-planner`.
        Planner = 4 => "planner",
        /// `uam-arm-driver`.
        ArmDriver = 5 => "arm-driver",
        /// `uam-mavlink-bridge`.
        MavlinkBridge = 6 => "mavlink-bridge",
        /// The `uam` command line (launcher, recorder, harnesses).
        Tool = 7 => "tool",
        /// `uam-recorder` (and `uam record`).
        Recorder = 8 => "recorder",
        /// `uam-zenoh-bridge` (topics to and from other machines).
        ZenohBridge = 9 => "zenoh-bridge",
    }
}

impl NodeId {
    /// The node id of a raw value, if it names one.
    pub fn from_u64(v: u64) -> Option<NodeId> {
        NodeId::try_from(v).ok()
    }
}

/// One hop of a message: which node handled it, when it received the input
/// and when it sent the output (both `CLOCK_MONOTONIC`, ns, also in sim-clock mode).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[type_name("uam::Hop")]
pub struct Hop {
    /// The [`NodeId`] of the handling node, as a number.
    pub node_id: u64,
    /// Monotonic time the input was received, ns.
    pub recv_ns: u64,
    /// Monotonic time the output was sent, ns.
    pub send_ns: u64,
}

/// The latency trace every message carries: the originating sample's
/// monotonic time, a trace id, and the hops so far.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[type_name("uam::Trace")]
pub struct Trace {
    /// Monotonic time of the originating sample (the mocap sample), ns.
    pub origin_ns: u64,
    /// An id shared by every message caused by one originating sample.
    pub trace_id: u64,
    /// Number of valid entries in `hops`.
    pub hop_count: u64,
    /// The hops, oldest first.
    pub hops: [Hop; MAX_HOPS],
}

impl Trace {
    /// A new trace that starts at a sample taken at monotonic time `origin_ns`
    /// by `node`, which sent it at `send_ns`.
    pub fn start(trace_id: u64, node: NodeId, origin_ns: u64, send_ns: u64) -> Self {
        let mut t = Trace {
            origin_ns,
            trace_id,
            ..Default::default()
        };
        t.push(Hop {
            node_id: node as u64,
            recv_ns: origin_ns,
            send_ns,
        });
        t
    }

    /// The valid hops, oldest first.
    pub fn hops(&self) -> &[Hop] {
        let n = (self.hop_count as usize).min(MAX_HOPS);
        &self.hops[..n]
    }

    /// Appends a hop. When the trace is full the last slot is overwritten, so
    /// that the final hop (the sink) is always the last one.
    pub fn push(&mut self, hop: Hop) {
        let n = (self.hop_count as usize).min(MAX_HOPS);
        if n < MAX_HOPS {
            self.hops[n] = hop;
            self.hop_count = n as u64 + 1;
        } else {
            self.hops[MAX_HOPS - 1] = hop;
        }
    }

    /// The last hop, if any.
    pub fn last(&self) -> Option<&Hop> {
        self.hops().last()
    }
}

/// The header every message starts with.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[type_name("uam::Header")]
pub struct Header {
    /// Sequence number per publisher, from 0.
    pub seq: u64,
    /// Sample time, ns: monotonic, or sim time in sim-clock mode.
    pub stamp_ns: u64,
    /// The latency trace.
    pub trace: Trace,
}
