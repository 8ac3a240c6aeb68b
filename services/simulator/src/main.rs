//! Loopback simulator of the UAM flight stack (SITL).

fn main() {}
