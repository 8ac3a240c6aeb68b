//! One module per subcommand of `uam`; each parses its arguments and calls
//! the crate that does the work.

#[cfg(feature = "bench")]
pub mod bench;
pub mod config;
pub mod echo;
#[cfg(feature = "sitl")]
pub mod faults;
pub mod hqp;
#[cfg(feature = "sitl")]
pub mod launch;
pub mod mavlink;
pub mod model;
pub mod override_latch;
pub mod record;
#[cfg(feature = "sitl")]
pub mod report;
#[cfg(feature = "sitl")]
pub mod sitl;
pub mod top;
pub mod trace;
#[cfg(feature = "view")]
pub mod view;
