//! Fixed-layout messages and topic names of the UAM flight stack.
//!
//! Every message is `#[repr(C)]`, `Copy` and [`ZeroCopySend`], made of plain
//! `f64`/`u64` fields and fixed arrays only, so that it can live in iceoryx2
//! shared memory and be read by any process. Every message starts with a
//! [`Header`] carrying its sequence number, its sample time and a [`Trace`]
//! of the hops it went through.
//!
//! Frames: world is ENU (z up), body is FLU (REP 103). Units are in the field
//! names (`_m`, `_mps`, `_rad`, `_radps`, `_ns`, `_us`).
//!
//! [`topics`] binds every topic name to its message type in one place:
//!
//! ```
//! use uam_msgs::{topics, MocapPose};
//! let t: uam_msgs::Topic<MocapPose> = topics::MOCAP_BODY;
//! assert_eq!(t.name(), "mocap/body");
//! ```
//!
//! Enums carried as a number in a message ([`Phase`], [`FlightMode`], [`LandedState`],
//! [`ServiceState`], [`SkipReason`], [`PlanMode`], [`Backend`], [`NodeId`])
//! are declared with [`wire_enum!`]: `TryFrom<u64>`, `name()`, `ALL` and
//! `Display` from one table. The reason bits of a [`UamState`] are
//! [`InvalidReasons`] (bitflags).
//!
//! [`counters`] names the slots of each service's [`Health::counters`].
//!
//! [`envelope`] holds the fixed physical limits (velocities, rates,
//! timeouts, gains) that validation and the drivers enforce.
//!
//! With the `serde` feature every message is `Serialize`/`Deserialize`.

pub mod counters;
pub mod envelope;
mod header;
mod messages;
pub mod stamp;
mod text;
pub mod topics;
mod wire;

pub use header::{Header, Hop, MAX_HOPS, NodeId, Trace};
pub use iceoryx2::prelude::ZeroCopySend;
pub use messages::*;
pub use text::Text;
pub use topics::Topic;
pub use wire::UnknownValue;

/// Largest number of arm joints a message can carry. The airframe's joint
/// count is a field of the messages, so a longer arm is a configuration
/// change, not a layout change.
pub const MAX_JOINTS: usize = 8;

/// Largest number of HQP levels [`PlannerStatus`] reports.
pub const MAX_LEVELS: usize = 6;

/// A message of the stack: a fixed-layout payload that starts with a [`Header`].
pub trait Message:
    Copy + Default + core::fmt::Debug + ZeroCopySend + Send + Sync + 'static
{
    /// The iceoryx2 type name of the payload (`uam::...`).
    const TYPE_NAME: &'static str;
    /// The version of the payload's layout: raised with every change of
    /// the type's fields, so that a reader on another machine (which gets
    /// the bytes as they are) refuses a layout it does not know.
    const LAYOUT_VERSION: u32 = 1;
    /// The header of the message.
    fn header(&self) -> &Header;
    /// The header of the message, mutable.
    fn header_mut(&mut self) -> &mut Header;
}
