//! A blocking VRPN tracker client (what `vrpn_Tracker_Remote` does for
//! `body@host`), for one or more trackers on one server.

use std::collections::BTreeMap;
use std::io::{ErrorKind, Read, Write};
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

use super::codec::{
    CONTROL_SENDER, CodecError, DEFAULT_PORT, DISCONNECT_MESSAGE, LOG_DESCRIPTION, MessageRef,
    PING_TYPE, PONG_TYPE, POS_QUAT_TYPE, PosQuat, SENDER_DESCRIPTION, TYPE_DESCRIPTION,
    UDP_DESCRIPTION, WireTime, decode_name_description, decode_udp_description,
    encode_connection_request, encode_cookie, encode_message, encode_name_description,
    encode_udp_description,
};
use super::stream::{Datagram, StreamDecoder, StreamItemRef};
use crate::{BodySample, ClientError, ClientStats, MocapClient};

/// How the client reaches the server.
///
/// The default is [`ConnectMode::Tcp`]: a companion computer on a lab
/// network opens one outgoing TCP connection and needs nothing to reach it
/// (no listening port, no firewall opening, no route back from the server to
/// the vehicle's address, which on Wi-Fi or behind NAT may not exist); a dead
/// server shows as a closed or silent socket at once; and every VRPN server
/// built on `vrpn_Connection_IP` accepts it. The price is TCP's
/// head-of-line blocking on a lossy link: a lost segment delays the reports
/// behind it, which the caller sees as arrival jitter (stamp on arrival).
/// [`ConnectMode::UdpRequest`] is what a plain `host:port` VRPN client does
/// and gets the reports over UDP, at the cost of the server connecting back
/// to the client.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ConnectMode {
    /// Connect by TCP to host:port (VRPN's `tcp://host:port`). The server
    /// then sends everything over this connection.
    #[default]
    Tcp,
    /// Listen on an ephemeral TCP port and ask the server, by a datagram
    /// "IP PORT\0" to its UDP port, to connect back (VRPN's plain
    /// `host:port`). With [`VrpnConfig::lossy_udp`], the client also offers a
    /// UDP port and the server sends the tracker reports there.
    UdpRequest,
}

/// What to connect to and how.
#[derive(Debug, Clone, PartialEq)]
pub struct VrpnConfig {
    /// Server host name or IPv4 address.
    pub host: String,
    /// Server port (TCP and UDP), 3883 by default.
    pub port: u16,
    /// Tracker names to watch (`body` for the device `body@host`); sample
    /// `body` indices follow this order.
    pub trackers: Vec<String>,
    /// The sensor whose reports count (rigid-body servers: 0).
    pub sensor: i32,
    /// TCP, or the UDP request with a TCP callback.
    pub mode: ConnectMode,
    /// In [`ConnectMode::UdpRequest`], offer a UDP port for the reports as
    /// the reference client does. Ignored with TCP (the reference server
    /// keeps a TCP-connected client on TCP only).
    pub lossy_udp: bool,
    /// Limit on connecting and the cookie exchange.
    pub connect_timeout: Duration,
    /// Interval of the UDP connection request's resends.
    pub request_interval: Duration,
    /// How long after the cookie the server may take to describe all watched
    /// trackers before the client gives up with [`ClientError::UnknownBody`].
    pub describe_grace: Duration,
    /// A watched tracker without a report for this long is reported as a
    /// `tracked = false` sample, and again every such interval while it
    /// stays silent: VRPN servers send nothing for a body they lost.
    pub untracked_after: Duration,
    /// Nothing at all received (reports, pongs) for this long is
    /// [`ClientError::Silent`]; `None` never gives up on silence.
    pub silence_timeout: Option<Duration>,
    /// Interval of the client's `vrpn_Base ping_message`; servers answer
    /// with a pong, which keeps a connection with no tracked body audible.
    pub ping_interval: Duration,
}

impl VrpnConfig {
    /// Defaults for `trackers` on `host`: port 3883, sensor 0, TCP, UDP data
    /// offered when asking by UDP, 3 s to connect, 1 s between requests,
    /// 500 ms to describe, untracked after 50 ms, silent after 2 s, ping
    /// every 500 ms.
    pub fn new<S: Into<String>>(
        host: impl Into<String>,
        trackers: impl IntoIterator<Item = S>,
    ) -> Self {
        Self {
            host: host.into(),
            port: DEFAULT_PORT,
            trackers: trackers.into_iter().map(Into::into).collect(),
            sensor: 0,
            mode: ConnectMode::default(),
            lossy_udp: true,
            connect_timeout: Duration::from_secs(3),
            request_interval: Duration::from_secs(1),
            describe_grace: Duration::from_millis(500),
            untracked_after: Duration::from_millis(50),
            silence_timeout: Some(Duration::from_secs(2)),
            ping_interval: Duration::from_millis(500),
        }
    }
}

/// The client's own ids, which it describes to the server after the cookie.
const MY_PING_TYPE: i32 = 0;
const MY_TYPES: [&str; 3] = [PING_TYPE, PONG_TYPE, POS_QUAT_TYPE];

#[derive(Debug, Clone, Copy)]
struct BodyState {
    last_report: Option<Instant>,
    last_untracked: Option<Instant>,
    position_m: [f64; 3],
    quat_xyzw: [f64; 4],
}

/// A connected VRPN client. Poses are as the server sends them; sample
/// times are the caller's to take on arrival (header times are the
/// server's wall clock and are ignored). VRPN gives no latency, error or
/// frame number: those fields are `None`.
///
/// A TCP message whose length is out of bounds ends the connection (`Err`
/// from [`MocapClient::poll`]), as the reference does: the stream's framing,
/// and with it any description, is lost. A bad payload in a well-framed
/// message, or a bad datagram, is counted and dropped.
#[derive(Debug)]
pub struct VrpnClient {
    cfg: VrpnConfig,
    server: SocketAddr,
    tcp: TcpStream,
    udp: Option<UdpSocket>,
    decoder: StreamDecoder,
    senders: BTreeMap<i32, String>,
    types: BTreeMap<i32, String>,
    pos_quat_type: Option<i32>,
    bodies: Vec<BodyState>,
    tx: Vec<u8>,
    tx_seq: u32,
    last_rx: Instant,
    last_ping: Instant,
    connected_at: Instant,
    pending: Vec<BodySample>,
    /// A connection error held back until the samples before it are out.
    failed: Option<ClientError>,
    stats: ClientStats,
    rx: Vec<u8>,
}

fn io_err(context: String) -> impl FnOnce(std::io::Error) -> ClientError {
    move |source| ClientError::Io { context, source }
}

impl VrpnClient {
    /// Connects, exchanges cookies and descriptions, and checks that the
    /// server offers every watched tracker.
    pub fn connect(cfg: VrpnConfig) -> Result<Self, ClientError> {
        if cfg.trackers.is_empty() {
            return Err(ClientError::Protocol("no tracker names to watch".into()));
        }
        let target = format!("{}:{}", cfg.host, cfg.port);
        let server = target
            .to_socket_addrs()
            .map_err(io_err(format!("resolving {target}")))?
            .find(SocketAddr::is_ipv4)
            .ok_or_else(|| ClientError::Protocol(format!("{target} has no IPv4 address")))?;
        let deadline = Instant::now() + cfg.connect_timeout;
        let (tcp, udp) = match cfg.mode {
            ConnectMode::Tcp => {
                let s = TcpStream::connect_timeout(&server, cfg.connect_timeout)
                    .map_err(io_err(format!("connecting to {server}")))?;
                (s, None)
            }
            ConnectMode::UdpRequest => {
                let s = request_callback(server, cfg.request_interval, deadline)?;
                let udp = if cfg.lossy_udp {
                    Some(UdpSocket::bind(("0.0.0.0", 0)).map_err(io_err("binding UDP".into()))?)
                } else {
                    None
                };
                (s, udp)
            }
        };
        let _ = tcp.set_nodelay(true);
        tcp.set_write_timeout(Some(Duration::from_secs(1)))
            .map_err(io_err(format!("configuring {server}")))?;
        let now = Instant::now();
        let n = cfg.trackers.len();
        let mut client = VrpnClient {
            server,
            tcp,
            udp,
            decoder: StreamDecoder::with_cookie(),
            senders: BTreeMap::new(),
            types: BTreeMap::new(),
            pos_quat_type: None,
            bodies: vec![
                BodyState {
                    last_report: None,
                    last_untracked: None,
                    position_m: [0.0; 3],
                    quat_xyzw: [0.0, 0.0, 0.0, 1.0],
                };
                n
            ],
            tx: encode_cookie(0).to_vec(),
            tx_seq: 0,
            last_rx: now,
            last_ping: now,
            connected_at: now,
            pending: Vec::new(),
            failed: None,
            stats: ClientStats::default(),
            rx: vec![0u8; 1 << 16],
            cfg,
        };
        client.flush_tx()?;
        client.await_cookie(deadline)?;
        client.offer_udp()?;
        client.await_descriptions()?;
        client.introduce()?;
        client.connected_at = Instant::now();
        if client.udp.is_some() {
            client
                .tcp
                .set_nonblocking(true)
                .map_err(io_err(format!("configuring {server}")))?;
        }
        Ok(client)
    }

    /// The server's address.
    pub fn server_addr(&self) -> SocketAddr {
        self.server
    }

    /// Whether the client offered a UDP port for the reports.
    pub fn uses_udp(&self) -> bool {
        self.udp.is_some()
    }

    /// The tracker (sender) names the server has described, in id order.
    pub fn offered(&self) -> Vec<String> {
        self.senders
            .values()
            .filter(|s| *s != CONTROL_SENDER)
            .cloned()
            .collect()
    }

    fn await_cookie(&mut self, deadline: Instant) -> Result<(), ClientError> {
        loop {
            match self.decoder.next_item_ref() {
                Some(Ok(StreamItemRef::Cookie(_))) => return Ok(()),
                Some(Ok(StreamItemRef::Message(_))) => {
                    return Err(ClientError::Protocol("message before the cookie".into()));
                }
                Some(Err(e)) => {
                    return Err(ClientError::Protocol(format!("{} sent {e}", self.server)));
                }
                None => {}
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(ClientError::Silent {
                    addr: self.server.to_string(),
                    silent: self.cfg.connect_timeout,
                });
            }
            self.read_tcp_raw(deadline - now)?;
        }
    }

    /// Tells the server the UDP port for the reports, if the client has one.
    fn offer_udp(&mut self) -> Result<(), ClientError> {
        let Some(udp) = &self.udp else {
            return Ok(());
        };
        let local = |e| ClientError::Io {
            context: "local address".into(),
            source: e,
        };
        let host = self.tcp.local_addr().map_err(local)?.ip().to_string();
        let port = udp.local_addr().map_err(local)?.port();
        encode_udp_description(&mut self.tx, &host, port, WireTime::now(), self.tx_seq)
            .map_err(|e| ClientError::Protocol(format!("UDP description: {e}")))?;
        self.tx_seq += 1;
        self.flush_tx()
    }

    /// Describes the client's senders (the watched trackers) and types, and
    /// sends a first ping. Only after the server's descriptions were
    /// checked: a reference server registers every sender name a client
    /// describes and describes it back, which would hide an unknown tracker.
    fn introduce(&mut self) -> Result<(), ClientError> {
        let time = WireTime::now();
        let mut out = std::mem::take(&mut self.tx);
        let mut result: Result<(), CodecError> = Ok(());
        let senders = self.cfg.trackers.iter().map(String::as_str).enumerate();
        let types = MY_TYPES.iter().copied().enumerate();
        let descriptions = senders
            .map(|(id, n)| (SENDER_DESCRIPTION, id, n))
            .chain(types.map(|(id, n)| (TYPE_DESCRIPTION, id, n)));
        for (kind, id, name) in descriptions {
            let r = encode_name_description(&mut out, kind, id as i32, name, time, self.tx_seq);
            result = result.and(r);
            self.tx_seq += 1;
        }
        self.tx = out;
        result.map_err(|e| ClientError::Protocol(format!("tracker name: {e}")))?;
        self.queue_ping();
        self.flush_tx()
    }

    fn await_descriptions(&mut self) -> Result<(), ClientError> {
        let until = Instant::now() + self.cfg.describe_grace;
        loop {
            self.drain_decoder()?;
            let missing = self
                .cfg
                .trackers
                .iter()
                .find(|t| !self.senders.values().any(|s| s == *t))
                .cloned();
            let Some(name) = missing else {
                return Ok(());
            };
            let now = Instant::now();
            if now >= until {
                return Err(ClientError::UnknownBody {
                    name,
                    offered: self.offered().join(", "),
                });
            }
            self.read_tcp_raw(until - now)?;
        }
    }

    fn queue_ping(&mut self) {
        let _ = encode_message(
            &mut self.tx,
            WireTime::now(),
            0,
            MY_PING_TYPE,
            self.tx_seq,
            &[],
        );
        self.tx_seq += 1;
        self.last_ping = Instant::now();
    }

    /// Writes what it can of the outgoing bytes; a full socket buffer keeps
    /// the rest for later.
    fn flush_tx(&mut self) -> Result<(), ClientError> {
        while !self.tx.is_empty() {
            match self.tcp.write(&self.tx) {
                Ok(0) => return Err(self.closed()),
                Ok(n) => {
                    self.tx.drain(..n);
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => {
                    return Err(ClientError::Io {
                        context: format!("writing to {}", self.server),
                        source: e,
                    });
                }
            }
        }
        Ok(())
    }

    fn closed(&self) -> ClientError {
        ClientError::Io {
            context: format!("reading from {}", self.server),
            source: std::io::Error::new(
                ErrorKind::UnexpectedEof,
                "connection closed by the server",
            ),
        }
    }

    /// One read from the TCP socket into the decoder, waiting at most
    /// `wait` (blocking mode) or not at all (non-blocking mode). Returns
    /// whether bytes came.
    fn read_tcp_raw(&mut self, wait: Duration) -> Result<bool, ClientError> {
        let wait = wait.max(Duration::from_micros(100));
        let _ = self.tcp.set_read_timeout(Some(wait));
        match self.tcp.read(&mut self.rx) {
            Ok(0) => Err(self.closed()),
            Ok(n) => {
                self.decoder.push(&self.rx[..n]);
                self.last_rx = Instant::now();
                Ok(true)
            }
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) =>
            {
                Ok(false)
            }
            Err(e) => Err(ClientError::Io {
                context: format!("reading from {}", self.server),
                source: e,
            }),
        }
    }

    /// Handles every complete message the decoder holds, each read in
    /// place from the decoder's buffer.
    fn drain_decoder(&mut self) -> Result<(), ClientError> {
        // Out of `self` while its messages are handled (an empty decoder
        // holds no buffer); put back on every path.
        let mut decoder = std::mem::take(&mut self.decoder);
        let result = loop {
            match decoder.next_item_ref() {
                None => break Ok(()),
                Some(Ok(StreamItemRef::Message(m))) => self.handle(m),
                Some(Ok(StreamItemRef::Cookie(_))) => {}
                Some(Err(e)) => {
                    break Err(ClientError::Protocol(format!(
                        "TCP stream from {} lost its framing: {e}",
                        self.server
                    )));
                }
            }
        };
        self.decoder = decoder;
        result
    }

    /// Receives for at most `wait`, handling what arrives.
    fn receive(&mut self, wait: Duration) -> Result<(), ClientError> {
        if self.udp.is_none() {
            self.read_tcp_raw(wait)?;
            return self.drain_decoder();
        }
        // UDP data: the TCP socket is non-blocking; check it, then wait on
        // UDP in short slices so that TCP traffic (descriptions, pongs, a
        // close) is seen within a few milliseconds.
        while self.read_tcp_raw(Duration::ZERO)? {}
        self.drain_decoder()?;
        let slice = wait
            .min(Duration::from_millis(5))
            .max(Duration::from_micros(100));
        // The socket and the receive buffer are out of `self` while the
        // datagrams are handled; put back on every path.
        let Some(udp) = self.udp.take() else {
            return Ok(());
        };
        let mut buf = std::mem::take(&mut self.rx);
        let result = self.receive_udp(&udp, &mut buf, slice);
        self.rx = buf;
        self.udp = Some(udp);
        result
    }

    /// Waits at most `slice` for a datagram on `udp`, then takes what else
    /// is queued without waiting; each is handled in place in `buf`.
    fn receive_udp(
        &mut self,
        udp: &UdpSocket,
        buf: &mut [u8],
        slice: Duration,
    ) -> Result<(), ClientError> {
        let _ = udp.set_read_timeout(Some(slice));
        let (n, from) = match udp.recv_from(buf) {
            Ok(got) => got,
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) =>
            {
                return Ok(());
            }
            Err(e) => {
                return Err(ClientError::Io {
                    context: "reading UDP".into(),
                    source: e,
                });
            }
        };
        let peer = self.tcp_peer_ip();
        self.handle_datagram(peer, from.ip(), &buf[..n]);
        let _ = udp.set_nonblocking(true);
        while let Ok((n, from)) = udp.recv_from(buf) {
            self.handle_datagram(peer, from.ip(), &buf[..n]);
        }
        let _ = udp.set_nonblocking(false);
        Ok(())
    }

    /// Handles the messages of one datagram from `from`; a datagram from
    /// another host than the TCP peer is counted and dropped.
    fn handle_datagram(&mut self, peer: IpAddr, from: IpAddr, d: &[u8]) {
        if from != peer {
            self.stats.decode_errors += 1;
            self.stats.skipped_bytes += d.len() as u64;
            return;
        }
        self.last_rx = Instant::now();
        let mut it = Datagram::new(d);
        while let Some(m) = it.next() {
            match m {
                Ok(m) => self.handle(m),
                Err(_) => {
                    self.stats.decode_errors += 1;
                    self.stats.skipped_bytes += it.rest() as u64;
                }
            }
        }
    }

    fn tcp_peer_ip(&self) -> IpAddr {
        self.tcp
            .peer_addr()
            .map(|a| a.ip())
            .unwrap_or(self.server.ip())
    }

    fn body_of(&self, sender: i32) -> Option<usize> {
        let name = self.senders.get(&sender)?;
        self.cfg.trackers.iter().position(|t| t == name)
    }

    fn handle(&mut self, m: MessageRef<'_>) {
        let t = m.header.msg_type;
        match t {
            SENDER_DESCRIPTION | TYPE_DESCRIPTION => match decode_name_description(m.payload) {
                Ok(name) if t == SENDER_DESCRIPTION => {
                    self.senders.insert(m.header.sender, name);
                }
                Ok(name) => {
                    if name == POS_QUAT_TYPE {
                        self.pos_quat_type = Some(m.header.sender);
                    } else if self.pos_quat_type == Some(m.header.sender) {
                        self.pos_quat_type = None;
                    }
                    self.types.insert(m.header.sender, name);
                }
                Err(_) => self.stats.decode_errors += 1,
            },
            // Where the server takes lossy messages; this client sends none.
            UDP_DESCRIPTION if decode_udp_description(m).is_err() => {
                self.stats.decode_errors += 1;
            }
            UDP_DESCRIPTION => {}
            LOG_DESCRIPTION => {}
            DISCONNECT_MESSAGE => {
                self.senders.clear();
                self.types.clear();
                self.pos_quat_type = None;
            }
            _ if Some(t) == self.pos_quat_type => {
                let Some(body) = self.body_of(m.header.sender) else {
                    return;
                };
                let r = match PosQuat::decode(m.payload) {
                    Ok(r) => r,
                    Err(_) => {
                        self.stats.decode_errors += 1;
                        return;
                    }
                };
                if r.sensor != self.cfg.sensor {
                    return;
                }
                self.stats.frames += 1;
                let st = &mut self.bodies[body];
                st.last_report = Some(Instant::now());
                st.last_untracked = None;
                st.position_m = r.position;
                st.quat_xyzw = r.quat_xyzw;
                self.pending.push(BodySample {
                    body,
                    position_m: r.position,
                    quat_xyzw: r.quat_xyzw,
                    tracked: true,
                    mean_error_m: None,
                    system_latency_s: None,
                    frame: None,
                });
            }
            _ => {}
        }
    }

    /// When the next untracked sample may be due.
    fn next_untracked_due(&self, connected: Instant) -> Instant {
        self.bodies
            .iter()
            .map(|b| {
                b.last_untracked.or(b.last_report).unwrap_or(connected) + self.cfg.untracked_after
            })
            .min()
            .unwrap_or(connected + self.cfg.untracked_after)
    }

    fn emit_untracked(&mut self, now: Instant, connected: Instant) {
        let after = self.cfg.untracked_after;
        for (body, b) in self.bodies.iter_mut().enumerate() {
            let since = b.last_untracked.or(b.last_report).unwrap_or(connected);
            if now.duration_since(since) >= after {
                b.last_untracked = Some(now);
                self.stats.untracked += 1;
                self.pending.push(BodySample {
                    body,
                    position_m: b.position_m,
                    quat_xyzw: b.quat_xyzw,
                    tracked: false,
                    mean_error_m: None,
                    system_latency_s: None,
                    frame: None,
                });
            }
        }
    }
}

/// Listens on an ephemeral TCP port and sends "IP PORT\0" to the server's
/// UDP port until the server connects back or the deadline passes.
fn request_callback(
    server: SocketAddr,
    interval: Duration,
    deadline: Instant,
) -> Result<TcpStream, ClientError> {
    let listener =
        TcpListener::bind(("0.0.0.0", 0)).map_err(io_err("binding the callback port".into()))?;
    listener
        .set_nonblocking(true)
        .map_err(io_err("configuring the callback port".into()))?;
    let port = listener
        .local_addr()
        .map_err(io_err("callback port".into()))?
        .port();
    let mut next_request = Instant::now();
    loop {
        let now = Instant::now();
        if now >= next_request {
            // A fresh socket each time, as the reference does: a connected
            // UDP socket that got "port unreachable" fails its next send.
            let lob = UdpSocket::bind(("0.0.0.0", 0)).map_err(io_err("binding UDP".into()))?;
            lob.connect(server)
                .map_err(io_err(format!("UDP to {server}")))?;
            let ip = lob
                .local_addr()
                .map_err(io_err("local address".into()))?
                .ip();
            let _ = lob.send(&encode_connection_request(&ip.to_string(), port));
            next_request = now + interval;
        }
        match listener.accept() {
            Ok((s, _)) => {
                s.set_nonblocking(false)
                    .map_err(io_err("configuring the callback".into()))?;
                return Ok(s);
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {}
            Err(e) => {
                return Err(ClientError::Io {
                    context: "accepting the callback".into(),
                    source: e,
                });
            }
        }
        if Instant::now() >= deadline {
            return Err(ClientError::Silent {
                addr: server.to_string(),
                silent: interval.max(Duration::ZERO),
            });
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

impl MocapClient for VrpnClient {
    fn poll(&mut self, timeout: Duration, out: &mut Vec<BodySample>) -> Result<(), ClientError> {
        let start = Instant::now();
        let deadline = start + timeout;
        if let Some(e) = self.failed.take() {
            return Err(e);
        }
        let connected = self.connected_at;
        let mut tried = false;
        loop {
            let now = Instant::now();
            if now >= self.last_ping + self.cfg.ping_interval {
                self.queue_ping();
            }
            self.flush_tx()?;
            self.emit_untracked(now, connected);
            if !self.pending.is_empty() {
                out.append(&mut self.pending);
                return Ok(());
            }
            if let Some(limit) = self.cfg.silence_timeout {
                let silent = now.duration_since(self.last_rx);
                if silent > limit {
                    return Err(ClientError::Silent {
                        addr: self.server.to_string(),
                        silent,
                    });
                }
            }
            if now >= deadline && tried {
                return Ok(());
            }
            let mut until = deadline
                .min(self.next_untracked_due(connected))
                .min(self.last_ping + self.cfg.ping_interval);
            if let Some(limit) = self.cfg.silence_timeout {
                until = until.min(self.last_rx + limit + Duration::from_millis(1));
            }
            if let Err(e) = self.receive(until.saturating_duration_since(now)) {
                if self.pending.is_empty() {
                    return Err(e);
                }
                // Deliver the samples that came before the error first.
                self.failed = Some(e);
                out.append(&mut self.pending);
                return Ok(());
            }
            tried = true;
        }
    }

    fn stats(&self) -> ClientStats {
        let d = self.decoder.stats();
        ClientStats {
            decode_errors: self.stats.decode_errors + d.errors,
            skipped_bytes: self.stats.skipped_bytes + d.skipped_bytes,
            ..self.stats
        }
    }
}
