//! Simulated motion-capture servers for SITL and tests: a VRPN tracker server
//! and a NatNet (Motive) server on localhost, speaking the wire formats of
//! [`uam_mocap_proto`]. Simulation only: never on the vehicle.
//!
//! Both take a frame of [`ServedBody`] poses at a time and send it to their
//! connected clients; a body with `tracked = false` goes out as the real
//! system reports a lost body.

pub mod natnet;
pub mod vrpn;

/// One rigid body as a server sends it, in the mocap world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ServedBody {
    /// Rigid-body (NatNet) or tracker (VRPN) name.
    pub name: String,
    /// Position, m, mocap world frame.
    pub position_m: [f64; 3],
    /// Orientation quaternion (x, y, z, w), mocap world frame.
    pub quat_xyzw: [f64; 4],
    /// Whether the system tracks it in this frame.
    pub tracked: bool,
}
