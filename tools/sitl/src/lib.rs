//! `uam sitl` and `uam launch`: the stack as separate processes, supervised
//! the way systemd supervises its units.
//!
//! - [`launcher`]: start the simulator and the services, wait for every
//!   READY, run, record, stop cleanly, judge the run.
//! - [`console`]: the launcher's lines on stdout, which may close first.
//! - [`children`]: the child processes with their own `NOTIFY_SOCKET` and
//!   watchdog.
//! - [`cpu`]: CPU use of the run's processes over its steady window.
//! - [`fleet`]: `uam sitl --vehicles N`, several stacks watched over Zenoh.
//! - [`binaries`]: where the executables come from (built by the same cargo
//!   under `cargo run`, else next to `uam`).

pub mod binaries;
pub mod campaign;
pub mod children;
pub mod console;
pub mod cpu;
pub mod faults;
pub mod fleet;
pub mod launcher;
pub mod policy;
pub mod supervise;
