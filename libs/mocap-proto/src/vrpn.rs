//! VRPN 07.35: codec and client (to be filled).
