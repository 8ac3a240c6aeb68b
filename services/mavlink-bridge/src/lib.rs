//! MAVLink setpoint forwarder of the UAM flight stack.
