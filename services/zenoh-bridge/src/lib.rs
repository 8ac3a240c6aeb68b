//! `uam-zenoh-bridge`: selected topics of the stack to and from other
//! machines (ground stations, other vehicles) over Zenoh.
//!
//! | direction | topics | Zenoh key expression |
//! |---|---|---|
//! | out | `zenoh.publish` (default `state`, `plan/status`, `health/*`, `trace/hops`, `autopilot/state`) | `uam/<vehicle>/<topic>` |
//! | in | `zenoh.subscribe` (default none), never `plan/*` or `sim/*` | `uam/<other>/<topic>` → local `remote/<other>/<topic>` |
//! | out | its own health | `health/zenoh-bridge` |
//!
//! - [`wire`]: the payload is the message's fixed layout as it is; the
//!   attachment names its type and layout version, and a receiver refuses
//!   a layout it does not know (counted, with the reason in the health
//!   detail).
//! - [`fresh`]: age at arrival from Zenoh's HLC timestamps; a sample older
//!   than `zenoh.max_age_ms` is dropped and counted, never delivered late.
//! - [`settings`]: the `[zenoh]` table, the inbound rule, the Zenoh
//!   configuration.
//! - [`stats`]: counts per topic and per drop reason, for health.
//!
//! Inbound is read-only: whatever comes in is republished under
//! `remote/<vehicle>/<topic>`, which no onboard service reads, so nothing
//! from another machine reaches an actuator or the mission. Commands
//! (`plan/*`) and the simulator's clock (`sim/*`) are refused even when
//! `zenoh.subscribe` names them.
//!
//! The Zenoh session itself ([`bridge`], [`ground`]) is behind the cargo
//! feature `zenoh`, so that the default build of the workspace does not
//! compile Zenoh.

pub mod fresh;
pub mod key;
pub mod netns;
pub mod settings;
pub mod stats;
pub mod types;
pub mod wire;

#[cfg(feature = "zenoh")]
pub mod bridge;
#[cfg(feature = "zenoh")]
pub mod ground;
#[cfg(feature = "zenoh")]
pub mod session;
/// The Zenoh crate this bridge is built on, for tools and tests that
/// speak to it directly.
#[cfg(feature = "zenoh")]
pub use zenoh;

pub use fresh::{Freshness, Verdict};
pub use settings::{Settings, SettingsError};
pub use stats::{Drop, Stats};
pub use wire::WireError;
