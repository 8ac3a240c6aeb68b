//! VRPN 07.35, the tracker protocol of Vicon Tracker, OptiTrack Motive,
//! Qualisys QTM and the reference `vrpn_server`: codec and client.
//!
//! - [`codec`]: the cookie, the message header, the system messages
//!   (sender, type and UDP descriptions), the UDP connection request and
//!   `vrpn_Tracker Pos_Quat`; encoders for both sides.
//! - [`stream`]: incremental decoding of a TCP stream and of datagrams.
//! - [`client`]: [`VrpnClient`], a blocking [`crate::MocapClient`].
//!
//! Ids are per connection and per direction: each side numbers its own
//! senders and types and describes them to the other, so a report's sender
//! id means a tracker name only through the server's sender descriptions.
//!
//! A VRPN tracker server sends no report for a body it does not track (the
//! reference's DTrack and PhaseSpace drivers skip untracked bodies, and
//! Vicon Tracker stops streaming an occluded object). The client therefore
//! turns silence into `tracked = false` samples after
//! [`VrpnConfig::untracked_after`].

pub mod client;
pub mod codec;
pub mod stream;

pub use client::{ConnectMode, VrpnClient, VrpnConfig};
pub use codec::{CodecError, PosQuat};
pub use stream::{Datagram, StreamDecoder, StreamItem, StreamItemRef};
