//! Kinematics of an unmanned aerial manipulator: DH forward kinematics, Jacobians, task functions.
