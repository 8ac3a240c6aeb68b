//! Arm servo driver service of the UAM flight stack.

fn main() {}
