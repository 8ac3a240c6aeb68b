//! NatNet 3.x/4.x: codec and client (to be filled).
