//! Motion-capture wire protocols: VRPN and NatNet.
//!
//! - [`vrpn`]: the VRPN 07.35 connection (cookie, message headers, sender and
//!   type descriptions) and `vrpn_Tracker Pos_Quat` reports.
//! - [`natnet`]: OptiTrack NatNet 3.x/4.x packets (connect, server info,
//!   model definitions, frames of data).
//!
//! Each protocol has a pure codec (bytes in, values out, never a panic on any
//! input) and a blocking socket client that implements [`MocapClient`].
//! Poses are given as the mocap system sends them, in its own world frame;
//! mapping to ENU is the caller's job. The crate knows no configuration file.

pub mod natnet;
pub mod vrpn;

use std::time::Duration;

/// One rigid body's pose in one mocap frame, in the mocap system's world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodySample {
    /// Index of the body in the list of names the client was asked to track.
    pub body: usize,
    /// Position, m, in the mocap world frame.
    pub position_m: [f64; 3],
    /// Orientation quaternion (x, y, z, w), mocap world frame.
    pub quat_xyzw: [f64; 4],
    /// Whether the system reports the body as tracked in this frame.
    pub tracked: bool,
    /// Mean marker error, m, when the protocol reports one.
    pub mean_error_m: Option<f64>,
    /// Latency the mocap system itself reports for this frame (capture to
    /// send), s, when the protocol gives one.
    pub system_latency_s: Option<f64>,
    /// The system's frame number, when the protocol gives one.
    pub frame: Option<u64>,
}

/// Counters a client keeps; decoding errors are counted, never fatal.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClientStats {
    /// Frames (or reports) received and decoded.
    pub frames: u64,
    /// Samples of watched bodies that said untracked.
    pub untracked: u64,
    /// Packets or messages that failed to decode and were dropped.
    pub decode_errors: u64,
    /// Bytes skipped while resynchronising a stream.
    pub skipped_bytes: u64,
}

/// A connected mocap client.
pub trait MocapClient {
    /// Waits at most `timeout` for data and appends the samples of watched
    /// bodies to `out`. Returns `Ok` with nothing appended on a timeout.
    /// An `Err` means the connection is lost: drop the client and connect
    /// again.
    fn poll(&mut self, timeout: Duration, out: &mut Vec<BodySample>) -> Result<(), ClientError>;

    /// The counters so far.
    fn stats(&self) -> ClientStats;
}

/// Why a client could not connect or lost its connection.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// A socket operation failed (connect, read, write).
    #[error("{context}: {source}")]
    Io {
        /// What was being done, naming the address.
        context: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The server answered with something that is not the protocol.
    #[error("protocol error: {0}")]
    Protocol(String),
    /// The server does not know a body the client was asked to track.
    #[error("the server has no rigid body or tracker named {name:?} (it offers: {offered})")]
    UnknownBody {
        /// The name asked for.
        name: String,
        /// The names the server offers, comma separated.
        offered: String,
    },
    /// The server went silent for longer than the client's timeout.
    #[error("no data from {addr} for {silent:?}")]
    Silent {
        /// The server's address.
        addr: String,
        /// How long it was silent.
        silent: Duration,
    },
}
