//! Multi-process system tests of the UAM flight stack.
