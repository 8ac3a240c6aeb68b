//! MAVLink pieces shared by the bridge and the simulator: PX4 modes, setpoints, an emulated PX4-like autopilot.
