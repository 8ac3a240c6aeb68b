//! HQP planning service of the UAM flight stack.
