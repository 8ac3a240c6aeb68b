//! State estimation service of the UAM flight stack.
