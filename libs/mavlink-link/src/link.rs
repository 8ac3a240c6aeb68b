//! A MAVLink 2 link from a URL: UDP (`udpin:`, `udpout:`) or serial (`serial:`).
//!
//! - `udpin:<host>:<port>` binds the address and replies to the last peer that
//!   sent an accepted frame: valid, correctly signed when the link signs,
//!   and from the configured peer's system and component ids
//!   ([`LinkConfig::peer_ids`]) when they are set. Port 0 binds an
//!   ephemeral port; read it back with [`MavLink::local_addr`].
//! - `udpout:<host>:<port>` binds an ephemeral port and sends to the address.
//! - `serial:<device>:<baud>` opens the device through `mavlink::connect`.
//!
//! On UDP every datagram is decoded on its own: a datagram with no valid
//! MAVLink frame is counted as garbage and dropped, frames with a bad
//! signature are counted and dropped, and the reply peer of `udpin` only
//! follows senders of accepted frames of the configured peer (garbage, an
//! unsigned or forged frame, or another system's frame cannot redirect the
//! link).
//! Nothing received is ever an error; receive errors are only socket errors.
//!
//! Signing keys: a key file holds the 32-byte MAVLink 2 secret key either as
//! exactly 32 raw bytes, or as 64 hexadecimal characters (surrounding white
//! space, such as a final newline, is ignored). It must be owned by the user
//! that reads it and readable by nobody else (mode 0600 or stricter). See
//! [`load_signing_key`].
//!
//! Signing follows the MAVLink 2 specification through the `mavlink`
//! crate's [`SigningData`]: outgoing timestamps in 10 µs units since
//! 2015-01-01 00:00 UTC, never going back; incoming frames checked per
//! stream (link id, system id, component id), a frame whose timestamp is
//! not newer than the last accepted one of its stream dropped (replay), a
//! new stream more than a minute older than the newest timestamp seen
//! dropped too.

use std::collections::VecDeque;
use std::io;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use mavlink::dialects::common::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::{
    MAVLinkMessageRaw, MavConnection, MavHeader, MavlinkReader, MavlinkVersion, Message,
    SigningConfig, SigningData,
};

use mavlink::consts::v2::IFLAG_SIGNED;

use crate::LinkError;

/// Largest UDP datagram read in one go.
const MAX_DATAGRAM: usize = 65_536;
/// Datagrams still read after a receive deadline when they are already queued.
const MAX_DRAIN_AFTER_DEADLINE: u32 = 1024;

/// MAVLink 2 signing of a link. Its `Debug` output hides the key.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningSettings {
    /// The 32-byte secret key.
    pub key: [u8; 32],
    /// Link id placed in outgoing signatures.
    pub link_id: u8,
    /// Sign every outgoing frame.
    pub sign_outgoing: bool,
    /// Accept unsigned (and MAVLink 1) frames too. `false` is the safe default.
    pub allow_unsigned: bool,
    /// Message ids accepted unsigned even so (PX4's allowlist, for the
    /// emulated autopilot); empty on the companion: nothing unsigned.
    pub accept_unsigned_ids: Vec<u32>,
}

impl std::fmt::Debug for SigningSettings {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SigningSettings")
            .field("key", &"<secret>")
            .field("link_id", &self.link_id)
            .field("sign_outgoing", &self.sign_outgoing)
            .field("allow_unsigned", &self.allow_unsigned)
            .field("accept_unsigned_ids", &self.accept_unsigned_ids)
            .finish()
    }
}

impl SigningSettings {
    /// Signs outgoing frames and accepts only signed ones, with the key from
    /// `path` (see [`load_signing_key`]).
    pub fn from_key_file(path: &Path, link_id: u8) -> Result<Self, LinkError> {
        Ok(Self::with_key(load_signing_key(path)?, link_id))
    }

    /// Signs outgoing frames and accepts only signed ones, with `key`.
    pub fn with_key(key: [u8; 32], link_id: u8) -> Self {
        Self {
            key,
            link_id,
            sign_outgoing: true,
            allow_unsigned: false,
            accept_unsigned_ids: Vec::new(),
        }
    }

    fn config(&self) -> SigningConfig {
        SigningConfig::new(
            self.key,
            self.link_id,
            self.sign_outgoing,
            self.allow_unsigned,
        )
    }
}

/// Reads a signing key file: 32 raw bytes, or 64 hex characters (white
/// space around it ignored). The file must be owned by the effective user
/// and neither group- nor other-accessible (mode 0600 or stricter,
/// [`check_key_file_mode`]), as PX4 keeps its own key file.
pub fn load_signing_key(path: &Path) -> Result<[u8; 32], LinkError> {
    use std::io::Read;
    let mut file = std::fs::File::open(path).map_err(|cause| LinkError::Io {
        context: format!("reading signing key {}", path.display()),
        cause,
    })?;
    let meta = file.metadata().map_err(|cause| LinkError::Io {
        context: format!("reading signing key {}", path.display()),
        cause,
    })?;
    check_key_file_mode(path, &meta)?;
    let mut bytes = Vec::with_capacity(80);
    file.read_to_end(&mut bytes)
        .map_err(|cause| LinkError::Io {
            context: format!("reading signing key {}", path.display()),
            cause,
        })?;
    parse_signing_key(&bytes)
}

/// Refuses a key file that another user owns, or that its group or others
/// may read, write or execute.
pub fn check_key_file_mode(path: &Path, meta: &std::fs::Metadata) -> Result<(), LinkError> {
    use std::os::unix::fs::MetadataExt;
    let mode = meta.mode() & 0o7777;
    let euid = nix::unistd::geteuid().as_raw();
    if mode & 0o077 != 0 {
        return Err(LinkError::KeyFileMode {
            path: path.to_path_buf(),
            reason: format!(
                "mode {mode:04o} lets its group or others at it: it must be 0600 or stricter \
                 (chmod 600 {})",
                path.display()
            ),
        });
    }
    if meta.uid() != euid {
        return Err(LinkError::KeyFileMode {
            path: path.to_path_buf(),
            reason: format!(
                "owned by uid {}, not by the user reading it (uid {euid})",
                meta.uid()
            ),
        });
    }
    Ok(())
}

/// Parses the contents of a signing key file (see [`load_signing_key`]).
pub fn parse_signing_key(bytes: &[u8]) -> Result<[u8; 32], LinkError> {
    if let Ok(raw) = <[u8; 32]>::try_from(bytes) {
        return Ok(raw);
    }
    let text = bytes.trim_ascii();
    if text.len() != 64 {
        return Err(LinkError::SigningKey(format!(
            "expected 32 raw bytes or 64 hex characters, got {} bytes",
            bytes.len()
        )));
    }
    let mut key = [0u8; 32];
    for (i, pair) in text.chunks_exact(2).enumerate() {
        let hex = |c: u8| (c as char).to_digit(16);
        match (hex(pair[0]), hex(pair[1])) {
            (Some(h), Some(l)) => key[i] = (h * 16 + l) as u8,
            _ => {
                return Err(LinkError::SigningKey(format!(
                    "non-hexadecimal character near position {}",
                    2 * i
                )));
            }
        }
    }
    Ok(key)
}

/// Where a link goes, parsed from its URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// Listen on this address; reply to the last valid sender.
    UdpIn(SocketAddr),
    /// Send to this address from an ephemeral port.
    UdpOut(SocketAddr),
    /// A serial device and its baud rate.
    Serial {
        /// Device path, e.g. `/dev/ttyACM0`.
        device: PathBuf,
        /// Baud rate.
        baud: u32,
    },
}

impl Endpoint {
    /// Parses `udpin:<host>:<port>`, `udpout:<host>:<port>` or `serial:<device>:<baud>`.
    pub fn parse(url: &str) -> Result<Self, LinkError> {
        let bad = |why: &str| LinkError::InvalidUrl {
            url: url.to_owned(),
            reason: why.to_owned(),
        };
        let (scheme, rest) = url.split_once(':').ok_or_else(|| bad("no scheme"))?;
        let resolve = |rest: &str| -> Result<SocketAddr, LinkError> {
            rest.to_socket_addrs()
                .map_err(|e| bad(&format!("bad address: {e}")))?
                .next()
                .ok_or_else(|| bad("address resolves to nothing"))
        };
        match scheme {
            "udpin" => Ok(Self::UdpIn(resolve(rest)?)),
            "udpout" => Ok(Self::UdpOut(resolve(rest)?)),
            "serial" => {
                let (device, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| bad("expected serial:<device>:<baud>"))?;
                let baud: u32 = baud.parse().map_err(|_| bad("bad baud rate"))?;
                if device.is_empty() || baud == 0 {
                    return Err(bad("empty device or zero baud rate"));
                }
                Ok(Self::Serial {
                    device: PathBuf::from(device),
                    baud,
                })
            }
            _ => Err(bad("scheme must be udpin, udpout or serial")),
        }
    }
}

/// Settings of a link.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkConfig {
    /// `udpin:…`, `udpout:…` or `serial:…` (see the module docs).
    pub url: String,
    /// Our system id in sent headers.
    pub system_id: u8,
    /// Our component id in sent headers (191 for the onboard computer).
    pub component_id: u8,
    /// MAVLink 2 signing, if any.
    pub signing: Option<SigningSettings>,
    /// The peer's (system id, component id): a `udpin` link learns where to
    /// send only from an accepted frame of these ids. `None`: from any
    /// accepted frame (a ground-station port that any client may use).
    pub peer_ids: Option<(u8, u8)>,
}

impl LinkConfig {
    /// An unsigned link that learns its peer from any valid frame.
    pub fn new(url: impl Into<String>, system_id: u8, component_id: u8) -> Self {
        Self {
            url: url.into(),
            system_id,
            component_id,
            signing: None,
            peer_ids: None,
        }
    }
}

/// Counters of a link, since it was opened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkStats {
    /// Messages received and decoded.
    pub rx_messages: u64,
    /// UDP datagrams received (any content).
    pub rx_datagrams: u64,
    /// UDP datagrams with no valid MAVLink frame, dropped.
    pub rx_garbage_datagrams: u64,
    /// Frames dropped because of a missing or wrong signature.
    pub rx_bad_signature: u64,
    /// CRC-valid frames whose payload did not decode (e.g. a bad enum value).
    pub rx_parse_errors: u64,
    /// Receive errors of the socket or device (other than timeouts).
    pub rx_io_errors: u64,
    /// Messages sent.
    pub tx_messages: u64,
    /// Sends that failed.
    pub tx_errors: u64,
    /// Sends skipped because a `udpin` link has not heard from a peer yet.
    pub tx_no_peer: u64,
}

#[derive(Default)]
struct Counters {
    rx_messages: AtomicU64,
    rx_datagrams: AtomicU64,
    rx_garbage_datagrams: AtomicU64,
    rx_bad_signature: AtomicU64,
    rx_parse_errors: AtomicU64,
    rx_io_errors: AtomicU64,
    tx_messages: AtomicU64,
    tx_errors: AtomicU64,
    tx_no_peer: AtomicU64,
}

/// What a received frame's signature (or its absence) is worth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Trust {
    /// Correctly signed, or on a link without signing (or allowing unsigned).
    Authenticated,
    /// Unsigned, but of a message the link accepts unsigned (PX4's list):
    /// delivered, never a reason to change where replies go.
    Allowlisted,
    /// Unsigned or wrongly signed: dropped and counted.
    Rejected,
}

fn bump(c: &AtomicU64) {
    c.fetch_add(1, Ordering::Relaxed);
}

struct UdpRx {
    buf: Vec<u8>,
    queue: VecDeque<(MavHeader, MavMessage)>,
}

struct UdpLink {
    socket: UdpSocket,
    learn_peer: bool,
    peer_ids: Option<(u8, u8)>,
    peer: Mutex<Option<SocketAddr>>,
    rx: Mutex<UdpRx>,
}

enum Transport {
    Udp(UdpLink),
    Serial(Box<mavlink::Connection<MavMessage>>),
}

/// A MAVLink 2 link. All methods take `&self`: one thread may block in
/// [`MavLink::recv_timeout`] while another sends.
pub struct MavLink {
    transport: Transport,
    system_id: u8,
    component_id: u8,
    sequence: AtomicU8,
    signing: Mutex<Option<Signing>>,
    counters: Counters,
}

/// What one datagram held.
#[derive(Default)]
struct Decoded {
    /// Frames accepted and queued.
    accepted: usize,
    /// Frames dropped for a missing or wrong signature (or a replay).
    bad_signature: usize,
    /// One of the accepted frames came from the configured peer.
    from_peer: bool,
}

/// The signing state of a link: the crate's [`SigningData`] (timestamps and
/// the per-stream replay check) and what is accepted unsigned.
struct Signing {
    data: std::sync::Arc<SigningData>,
    allow_unsigned: bool,
    accept_unsigned_ids: Vec<u32>,
}

impl Signing {
    fn new(s: &SigningSettings) -> Self {
        Self {
            data: std::sync::Arc::new(SigningData::from_config(s.config())),
            allow_unsigned: s.allow_unsigned,
            accept_unsigned_ids: s.accept_unsigned_ids.clone(),
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

fn io_err(context: impl Into<String>) -> impl FnOnce(io::Error) -> LinkError {
    let context = context.into();
    move |cause| LinkError::Io { context, cause }
}

fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}

impl MavLink {
    /// Opens the link of `config`.
    pub fn open(config: &LinkConfig) -> Result<Self, LinkError> {
        let transport = match Endpoint::parse(&config.url)? {
            Endpoint::UdpIn(addr) => {
                let socket = UdpSocket::bind(addr).map_err(io_err(format!("binding {addr}")))?;
                Self::udp(socket, None, config.peer_ids)
            }
            Endpoint::UdpOut(addr) => {
                let local: SocketAddr = if addr.is_ipv4() {
                    ([0, 0, 0, 0], 0).into()
                } else {
                    (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
                };
                let socket = UdpSocket::bind(local).map_err(io_err("binding an ephemeral port"))?;
                Self::udp(socket, Some(addr), config.peer_ids)
            }
            Endpoint::Serial { .. } => {
                let mut conn = mavlink::connect::<MavMessage>(&config.url)
                    .map_err(io_err(format!("opening {}", config.url)))?;
                conn.set_protocol_version(MavlinkVersion::V2);
                conn.set_allow_recv_any_version(true);
                conn.setup_signing(config.signing.as_ref().map(SigningSettings::config));
                Transport::Serial(Box::new(conn))
            }
        };
        Ok(Self {
            transport,
            system_id: config.system_id,
            component_id: config.component_id,
            sequence: AtomicU8::new(0),
            signing: Mutex::new(config.signing.as_ref().map(Signing::new)),
            counters: Counters::default(),
        })
    }

    fn udp(socket: UdpSocket, peer: Option<SocketAddr>, peer_ids: Option<(u8, u8)>) -> Transport {
        Transport::Udp(UdpLink {
            socket,
            learn_peer: peer.is_none(),
            peer_ids,
            peer: Mutex::new(peer),
            rx: Mutex::new(UdpRx {
                buf: vec![0; MAX_DATAGRAM],
                queue: VecDeque::new(),
            }),
        })
    }

    /// Our system id.
    pub fn system_id(&self) -> u8 {
        self.system_id
    }

    /// Our component id.
    pub fn component_id(&self) -> u8 {
        self.component_id
    }

    /// The bound local address of a UDP link (`None` for serial).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        match &self.transport {
            Transport::Udp(u) => u.socket.local_addr().ok(),
            Transport::Serial(_) => None,
        }
    }

    /// Where a UDP link sends to now (`None` before a `udpin` link heard a peer, and for serial).
    pub fn peer_addr(&self) -> Option<SocketAddr> {
        match &self.transport {
            Transport::Udp(u) => *u.peer.lock().unwrap_or_else(|p| p.into_inner()),
            Transport::Serial(_) => None,
        }
    }

    /// Whether the link signs and verifies now.
    pub fn signing_active(&self) -> bool {
        lock(&self.signing).is_some()
    }

    /// Replaces the signing of a UDP link from now on (`None`: unsigned,
    /// everything accepted), as a `SETUP_SIGNING` does on an autopilot. The
    /// new key starts with fresh streams; outgoing timestamps stay at least
    /// the current time. A serial link keeps the signing it was opened with.
    pub fn set_signing(&self, signing: Option<&SigningSettings>) {
        *lock(&self.signing) = signing.map(Signing::new);
    }

    /// A snapshot of the counters.
    pub fn stats(&self) -> LinkStats {
        let c = &self.counters;
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        LinkStats {
            rx_messages: g(&c.rx_messages),
            rx_datagrams: g(&c.rx_datagrams),
            rx_garbage_datagrams: g(&c.rx_garbage_datagrams),
            rx_bad_signature: g(&c.rx_bad_signature),
            rx_parse_errors: g(&c.rx_parse_errors),
            rx_io_errors: g(&c.rx_io_errors),
            tx_messages: g(&c.tx_messages),
            tx_errors: g(&c.tx_errors),
            tx_no_peer: g(&c.tx_no_peer),
        }
    }

    /// Sends `msg` with our system and component id. Returns the bytes written,
    /// 0 when a `udpin` link has no peer yet (counted, not an error).
    pub fn send(&self, msg: &MavMessage) -> Result<usize, LinkError> {
        self.send_as(self.component_id, msg)
    }

    /// Like [`MavLink::send`] with another component id of our system.
    pub fn send_as(&self, component_id: u8, msg: &MavMessage) -> Result<usize, LinkError> {
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id,
            sequence: self.sequence.fetch_add(1, Ordering::Relaxed),
        };
        let result = match &self.transport {
            Transport::Udp(u) => {
                let Some(peer) = *u.peer.lock().unwrap_or_else(|p| p.into_inner()) else {
                    bump(&self.counters.tx_no_peer);
                    return Ok(0);
                };
                // On the stack: a MAVLink 2 frame is at most 280 bytes
                // (header 10, payload 255, checksum 2, signature 13).
                let mut frame = [0u8; 280];
                let signing = lock(&self.signing).as_ref().map(|s| s.data.clone());
                mavlink::write_versioned_msg_signed(
                    &mut io::Cursor::new(&mut frame[..]),
                    MavlinkVersion::V2,
                    header,
                    msg,
                    signing.as_deref(),
                )
                .map_err(|e| LinkError::Encode(e.to_string()))
                .and_then(|len| {
                    u.socket
                        .send_to(&frame[..len], peer)
                        .map_err(|e| io_err(format!("sending to {peer}"))(e))
                })
            }
            Transport::Serial(conn) => conn.send(&header, msg).map_err(|e| match e {
                mavlink::error::MessageWriteError::Io(cause) => LinkError::Io {
                    context: "writing to the serial port".into(),
                    cause,
                },
                other => LinkError::Encode(other.to_string()),
            }),
        };
        match &result {
            Ok(_) => bump(&self.counters.tx_messages),
            Err(_) => bump(&self.counters.tx_errors),
        }
        result
    }

    /// The next message if one is already there; never blocks (beyond the
    /// serial driver's 1 ms read timeout).
    pub fn try_recv(&self) -> Result<Option<(MavHeader, MavMessage)>, LinkError> {
        self.recv_timeout(Duration::ZERO)
    }

    /// Waits up to `timeout` for the next valid message. `Ok(None)` on timeout.
    /// Garbage, bad signatures and undecodable frames are counted and skipped.
    /// An `Err` is a socket or device error; the link stays usable.
    pub fn recv_timeout(
        &self,
        timeout: Duration,
    ) -> Result<Option<(MavHeader, MavMessage)>, LinkError> {
        let deadline = Instant::now() + timeout;
        match &self.transport {
            Transport::Udp(u) => self.recv_udp(u, deadline),
            Transport::Serial(conn) => self.recv_serial(conn, deadline),
        }
    }

    fn recv_udp(
        &self,
        u: &UdpLink,
        deadline: Instant,
    ) -> Result<Option<(MavHeader, MavMessage)>, LinkError> {
        let mut rx = u.rx.lock().unwrap_or_else(|p| p.into_inner());
        // After the deadline keep draining datagrams already queued (garbage
        // must not hide a valid frame behind it), but boundedly, so that a
        // flood cannot hold the caller.
        let mut after_deadline = 0;
        loop {
            if let Some(m) = rx.queue.pop_front() {
                return Ok(Some(m));
            }
            let remaining = deadline.saturating_duration_since(Instant::now());
            // A zero read timeout means "block forever" to the OS: use the smallest non-zero one.
            let wait = remaining.max(Duration::from_micros(1));
            u.socket
                .set_read_timeout(Some(wait))
                .map_err(io_err("setting the read timeout"))?;
            let UdpRx { buf, queue } = &mut *rx;
            match u.socket.recv_from(buf) {
                Ok((n, from)) => {
                    bump(&self.counters.rx_datagrams);
                    let d = self.decode_datagram(&buf[..n], queue, u.peer_ids);
                    if d.accepted == 0 && d.bad_signature == 0 {
                        bump(&self.counters.rx_garbage_datagrams);
                    }
                    // Only an accepted (authenticated, when signing) frame
                    // of the configured peer says where the peer is.
                    if d.from_peer && u.learn_peer {
                        *u.peer.lock().unwrap_or_else(|p| p.into_inner()) = Some(from);
                    }
                }
                Err(e) if is_timeout(&e) => {
                    if Instant::now() >= deadline {
                        return Ok(rx.queue.pop_front());
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::ConnectionRefused | io::ErrorKind::ConnectionReset
                    ) =>
                {
                    // An ICMP error for an earlier send; nothing to read.
                    bump(&self.counters.rx_io_errors);
                }
                Err(e) => {
                    bump(&self.counters.rx_io_errors);
                    return Err(LinkError::Io {
                        context: "receiving".into(),
                        cause: e,
                    });
                }
            }
            if rx.queue.is_empty() && Instant::now() >= deadline {
                after_deadline += 1;
                if after_deadline > MAX_DRAIN_AFTER_DEADLINE {
                    return Ok(None);
                }
            }
        }
    }

    /// Decodes every frame of one datagram into `queue`; returns how many
    /// were accepted, and whether one of them came from `peer_ids` (any
    /// accepted frame when `None`).
    fn decode_datagram(
        &self,
        datagram: &[u8],
        queue: &mut VecDeque<(MavHeader, MavMessage)>,
        peer_ids: Option<(u8, u8)>,
    ) -> Decoded {
        let mut reader = MavlinkReader::new(datagram);
        let mut d = Decoded::default();
        // Each raw read consumes at least one frame; a datagram holds at most len/12 frames.
        for _ in 0..=datagram.len() / 12 {
            let raw = match reader.read_any_raw_message::<MavMessage>() {
                Ok(raw) => raw,
                Err(MessageReadError::Io(_)) => break,
                Err(MessageReadError::Parse(_)) => {
                    bump(&self.counters.rx_parse_errors);
                    continue;
                }
            };
            let trust = self.trust(&raw);
            if trust == Trust::Rejected {
                bump(&self.counters.rx_bad_signature);
                d.bad_signature += 1;
                continue;
            }
            match MavMessage::parse(raw.version(), raw.message_id(), raw.payload()) {
                Ok(msg) => {
                    let header = MavHeader {
                        system_id: raw.system_id(),
                        component_id: raw.component_id(),
                        sequence: raw.sequence(),
                    };
                    bump(&self.counters.rx_messages);
                    // An unsigned frame let through by the allowlist is
                    // delivered, but never redirects the link.
                    d.from_peer |= trust == Trust::Authenticated
                        && peer_ids.is_none_or(|(sys, comp)| {
                            header.system_id == u32::from(sys) && header.component_id == comp
                        });
                    queue.push_back((header, msg));
                    d.accepted += 1;
                }
                Err(_) => bump(&self.counters.rx_parse_errors),
            }
        }
        d
    }

    fn trust(&self, raw: &MAVLinkMessageRaw) -> Trust {
        let guard = lock(&self.signing);
        let Some(signing) = guard.as_ref() else {
            return Trust::Authenticated;
        };
        let allowlisted = |id: u32| {
            if signing.allow_unsigned {
                Trust::Authenticated
            } else if signing.accept_unsigned_ids.contains(&id) {
                Trust::Allowlisted
            } else {
                Trust::Rejected
            }
        };
        match raw {
            MAVLinkMessageRaw::V1(m) => allowlisted(u32::from(m.message_id())),
            MAVLinkMessageRaw::V2(m) => {
                if m.incompatibility_flags() & IFLAG_SIGNED == 0 {
                    allowlisted(m.message_id())
                } else if signing.data.verify_signature(m) {
                    Trust::Authenticated
                } else {
                    Trust::Rejected
                }
            }
        }
    }

    fn recv_serial(
        &self,
        conn: &mavlink::Connection<MavMessage>,
        deadline: Instant,
    ) -> Result<Option<(MavHeader, MavMessage)>, LinkError> {
        loop {
            match conn.try_recv() {
                Ok(m) => {
                    bump(&self.counters.rx_messages);
                    return Ok(Some(m));
                }
                Err(MessageReadError::Parse(_)) => bump(&self.counters.rx_parse_errors),
                Err(MessageReadError::Io(e)) if is_timeout(&e) => {}
                Err(MessageReadError::Io(e)) => {
                    bump(&self.counters.rx_io_errors);
                    return Err(LinkError::Io {
                        context: "reading the serial port".into(),
                        cause: e,
                    });
                }
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
        }
    }
}
