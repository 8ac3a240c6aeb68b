//! OptiTrack NatNet (Motive) 3.0, 3.1, 4.0 and 4.1: codec and blocking client.
//!
//! Wire format (little-endian): every packet is a `u16` message id, a `u16`
//! payload byte count and the payload. The layout of model definitions and
//! frames depends on the server's NatNet version, which the server announces
//! in its `NAT_SERVERINFO` answer to `NAT_CONNECT`; [`decode`] takes that
//! version. Layouts follow the NatNet SDK's `PacketClient.cpp` and
//! `NatNetClient.py`:
//!
//! - 3.0/3.1: rigid bodies in a frame carry id, position, quaternion, mean
//!   marker error and params (bit 0 = tracking valid); the frame suffix has
//!   the camera mid-exposure, data-received and transmit timestamps (`u64`
//!   ticks of the server's high-resolution clock).
//! - 4.0: rigid-body descriptions also name their markers.
//! - 4.1: every frame section and every data description is prefixed with
//!   its byte count; frames carry assets and a precision timestamp.
//!
//! The client ([`NatNetClient`]) speaks unicast (frames arrive on the socket
//! that sent `NAT_CONNECT`) or multicast (frames arrive on the data port of a
//! multicast group).

mod client;
mod codec;

#[cfg(test)]
mod tests;

pub use client::{NatNetClient, NatNetConfig};
pub use codec::*;
