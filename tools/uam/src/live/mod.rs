//! Live views of a running stack, used by `uam top`, `uam echo` and
//! `uam trace live`: taps on its topics and the processes' CPU and memory.

pub mod tap;
#[cfg(feature = "zenoh")]
pub mod zenoh;
