//! The runtime every process of the UAM flight stack stands on.
//!
//! - [`Ipc`]: typed [`Publisher`]/[`Subscriber`] ports over iceoryx2
//!   publish-subscribe, each with an event service for wake-ups, under an
//!   IPC prefix that keeps parallel stacks apart.
//! - [`Runtime::spin`]: a wait loop that sleeps on an iceoryx2 WaitSet until
//!   an input arrives or a timer is due (no busy polling), and calls back
//!   with an [`Event`] to compare with the handle [`Runtime::attach`] or
//!   [`Runtime::timer`] returned (as iceoryx2's `WaitSetAttachmentId` is
//!   compared with its guard); it publishes the
//!   service's [`Health`](uam_msgs::Health) at the configured rate, speaks
//!   sd_notify (`READY=1`, `WATCHDOG=1` at half of `WATCHDOG_USEC`,
//!   `STOPPING=1`) when `NOTIFY_SOCKET` is set, and returns on SIGTERM or
//!   SIGINT.
//! - [`Clock`]: monotonic or sim time behind one interface; [`mono_ns`] for
//!   latency, always `CLOCK_MONOTONIC`.
//! - [`trace`]: copy an input's trace and append this process's hop.
//! - [`CommonArgs`]: `--airframe`, `--ipc-prefix`, `--clock`, `--set`.
//!
//! ```no_run
//! use uam_msgs::{topics, NodeId};
//! use uam_runtime::{CommonArgs, Flow, Runtime, Timer};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let args = CommonArgs::default();
//! let airframe = args.load_airframe()?;
//! let mut rt = Runtime::new("echo", NodeId::Tool, &args, &airframe)?;
//! let sub = rt.ipc().subscriber(&topics::STATE)?;
//! let state_in = rt.attach(&sub);
//! let tick = rt.timer(Timer::hz(1.0));
//! rt.spin(|_ctx, ev| {
//!     if ev.is(state_in) {
//!         while let Some(s) = sub.receive() {
//!             println!("{:?}", s.msg.body_position_w_m);
//!         }
//!     } else if ev.is(tick) {
//!         println!("{} receive errors so far", sub.errors());
//!     }
//!     Flow::Continue
//! })?;
//! # Ok(()) }
//! ```

mod args;
mod clock;
mod error;
mod ports;
pub mod procinfo;
mod run;
mod sched;
mod shm;
pub mod trace;

pub use args::{CommonArgs, ServiceCli};
pub use clock::{Clock, ClockMode, mono_ns};
pub use error::{IpcError, RuntimeError};
pub use ports::{
    BUFFER, Ipc, MAX_NODES, MAX_PUBLISHERS, MAX_SUBSCRIBERS, Publisher, Received, Subscriber,
    check_publishers, max_publishers, node_name, service_name,
};
pub use run::{Ctx, Event, Flow, HealthReport, Input, InputId, Runtime, Timer, TimerId};
pub use sched::{AffinityGuard, control_path, other_cpus, set_affinity, set_realtime};
pub use shm::{TORN_AGE, sweep_torn_shm};

/// Silences iceoryx2's log below errors (it warns on every start when no
/// config file is installed). `IOX2_LOG_LEVEL` still raises it.
pub fn quiet_iceoryx2() {
    use iceoryx2::prelude::{LogLevel, set_log_level_from_env_or};
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| set_log_level_from_env_or(LogLevel::Error));
}

/// Sets up `tracing` output on stderr (level from `RUST_LOG`, default info),
/// which journald collects under systemd.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    use std::io::IsTerminal;
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}
