//! The NatNet server (to be filled).
