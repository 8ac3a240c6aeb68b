//! The VRPN tracker server (to be filled).
