//! Fixed-layout messages and topic names of the UAM flight stack.
