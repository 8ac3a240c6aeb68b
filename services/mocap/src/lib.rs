//! Motion-capture service of the UAM flight stack (`uam-mocap`).
//!
//! Reads a real motion-capture system (VRPN: Vicon Tracker, Motive, QTM,
//! `vrpn_server`; or NatNet: OptiTrack Motive) through the clients of
//! `uam-mocap-proto`, maps each rigid-body sample from the mocap world into
//! ENU and publishes it.
//!
//! | direction | topic | type | use |
//! |---|---|---|---|
//! | in | (network) | VRPN `Pos_Quat` / NatNet frames | rigid bodies `mocap.body` and `mocap.target` |
//! | out | `mocap/body` | `MocapPose` | the vehicle's rigid body, per sample |
//! | out | `mocap/target` | `MocapPose` | the target's rigid body, per sample |
//! | out | `health/mocap` | `Health` | connection, rate, untracked ratio, counters |
//!
//! - Frames ([`pose::convert`]): `uam_kinematics::frames::MocapWorld` from
//!   `mocap.up_axis`, `mocap.world_offset_m` and `mocap.world_yaw_deg`; the
//!   rigid body's +x is the vehicle's forward axis.
//! - `tracked = 0` when the system says the body is lost, or the pose is
//!   non-finite or its quaternion's norm is off by more than
//!   [`pose::QUAT_NORM_TOLERANCE`] (then the pose is zeros).
//! - Stamps ([`pose::Stamper`]): the stack clock at receipt minus the latency
//!   (the system's own report where the protocol gives one, NatNet, plus
//!   `mocap.latency_ms`), never ahead of the clock and strictly increasing
//!   per topic. In sim-clock mode the latency is scaled by the clock's speed.
//! - Traces start at the mocap frame: origin = monotonic receipt minus the
//!   latency, first hop `NodeId::Mocap`, the trace id the frame number (or
//!   a count).
//! - Connection: any client error drops the client and reconnects after
//!   [`link::Backoff`] (100 ms doubling to 2 s). Errors are logged once per
//!   change with the configuration key and value to look at
//!   ([`Settings::explain_connect_error`]).
//!
//! Health ([`link::LinkHealth::report`]): `Error` while disconnected,
//! `Degraded` while connected with no frame in the last second or a body's
//! latest sample untracked, `Ok` otherwise; the detail names kind, host,
//! frame rate and what is untracked, or the last error. Counters:
//! [`uam_msgs::counters::Mocap`].
//!
//! `mocap.kind = "none"`: the binary says so and exits with status 2 (a
//! configuration error); its unit does not restart on it
//! (`RestartPreventExitStatus=2`).

pub mod link;
pub mod pose;
pub mod sample;
pub mod settings;

pub use link::{Backoff, LinkHealth};
pub use pose::{Converted, Stamper, convert, latency_ns, trace_id};
pub use sample::SampleOut;
pub use settings::{BODY, Settings, SettingsError, Source, TARGET};

/// Exit status for a configuration that gives the service nothing to do
/// (`mocap.kind = "none"`), which a restart cannot fix.
pub const EXIT_NO_MOCAP: i32 = 2;
