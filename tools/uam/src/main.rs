//! The operator's command line of the UAM flight stack.

fn main() {}
