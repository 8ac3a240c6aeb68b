//! Hierarchical quadratic programming with strict priorities, over clarabel and a native active-set solver.
