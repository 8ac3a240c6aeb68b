//! A VRPN tracker server on localhost, as `vrpn_server` with one
//! `vrpn_Tracker` per body: TCP and UDP on one port, clients accepted both
//! ways (a direct TCP connection, or a UDP request "IP PORT\0" that the
//! server answers by connecting back over TCP), the cookie exchange, then
//! the server's sender and type descriptions.
//!
//! A client that connected directly stays on TCP for everything, as the
//! reference's server keeps a TCP-requested endpoint (`d_tcp_only`). A
//! client that asked by UDP gets the server's UDP description, and once it
//! sends its own, the tracker reports go to that UDP port (the reference's
//! `vrpn_CONNECTION_LOW_LATENCY` class); descriptions and pongs stay on TCP.
//! Like the reference, a sender name a client describes is registered and
//! described back to every client (so clients check the server's
//! descriptions before describing their own).
//!
//! Untracked bodies: [`VrpnServer::publish`] sends no report for a body with
//! `tracked = false`, as VRPN tracker servers do (the reference's DTrack and
//! PhaseSpace drivers report a body only while it is tracked, and Vicon
//! Tracker stops streaming an occluded object). The client is what turns
//! the silence into untracked samples.

use std::collections::BTreeMap;
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use uam_mocap_proto::vrpn::codec::{
    CONTROL_SENDER, CodecError, MAX_DATAGRAM_LEN, Message, PING_TYPE, PONG_TYPE, POS_QUAT_TYPE,
    PosQuat, SENDER_DESCRIPTION, TYPE_DESCRIPTION, UDP_DESCRIPTION, WireTime,
    decode_connection_request, decode_name_description, decode_udp_description, encode_cookie,
    encode_message, encode_name_description, encode_udp_description,
};
use uam_mocap_proto::vrpn::{StreamDecoder, StreamItem};

use crate::ServedBody;

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum VrpnServerError {
    /// Binding or configuring a socket failed.
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A tracker name cannot be described (too long, or with a NUL).
    #[error("tracker name {name:?}: {source}")]
    BadName {
        /// The name.
        name: String,
        /// Why.
        #[source]
        source: CodecError,
    },
}

/// The connection types every VRPN connection registers first, then the
/// tracker and base types a `vrpn_Tracker` server registers.
const TYPES: [&str; 9] = [
    "VRPN_Connection_Got_First_Connection",
    "VRPN_Connection_Got_Connection",
    "VRPN_Connection_Dropped_Connection",
    "VRPN_Connection_Dropped_Last_Connection",
    POS_QUAT_TYPE,
    "vrpn_Tracker Velocity",
    "vrpn_Base text_message",
    PING_TYPE,
    PONG_TYPE,
];
const POS_QUAT_ID: i32 = 4;
const PONG_ID: i32 = 8;
/// A client that has not sent its cookie by then is dropped.
const COOKIE_TIMEOUT: Duration = Duration::from_secs(5);
/// A client that lets this much output pile up is dropped.
const MAX_BACKLOG: usize = 1 << 20;

#[derive(Debug)]
struct Peer {
    tcp: TcpStream,
    /// Where the callback went, for a client that asked by UDP.
    callback: Option<SocketAddr>,
    decoder: StreamDecoder,
    connected: bool,
    since: Instant,
    udp_in: Option<UdpSocket>,
    udp_out: Option<UdpSocket>,
    remote_senders: BTreeMap<i32, String>,
    remote_types: BTreeMap<i32, String>,
    tcp_seq: u32,
    udp_seq: u32,
    tx: Vec<u8>,
    dead: bool,
}

impl Peer {
    fn new(tcp: TcpStream, callback: Option<SocketAddr>) -> Self {
        let _ = tcp.set_nodelay(true);
        let _ = tcp.set_nonblocking(true);
        let mut p = Peer {
            tcp,
            callback,
            decoder: StreamDecoder::with_cookie(),
            connected: false,
            since: Instant::now(),
            udp_in: None,
            udp_out: None,
            remote_senders: BTreeMap::new(),
            remote_types: BTreeMap::new(),
            tcp_seq: 0,
            udp_seq: 0,
            tx: encode_cookie(0).to_vec(),
            dead: false,
        };
        p.flush();
        p
    }

    fn flush(&mut self) {
        while !self.tx.is_empty() && !self.dead {
            match self.tcp.write(&self.tx) {
                Ok(0) => self.dead = true,
                Ok(n) => {
                    self.tx.drain(..n);
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => self.dead = true,
            }
        }
        if self.tx.len() > MAX_BACKLOG {
            self.dead = true;
        }
    }

    fn send_tcp(&mut self, sender: i32, msg_type: i32, payload: &[u8]) {
        let seq = self.tcp_seq;
        if encode_message(
            &mut self.tx,
            WireTime::now(),
            sender,
            msg_type,
            seq,
            payload,
        )
        .is_ok()
        {
            self.tcp_seq += 1;
        }
    }

    fn describe(&mut self, kind: i32, id: i32, name: &str) {
        let seq = self.tcp_seq;
        if encode_name_description(&mut self.tx, kind, id, name, WireTime::now(), seq).is_ok() {
            self.tcp_seq += 1;
        }
    }

    /// After the client's cookie: the UDP description (UDP-requested
    /// clients only), then every sender and type description.
    fn finish_setup(&mut self, senders: &[String]) {
        self.connected = true;
        if self.callback.is_some()
            && let Ok(sock) = UdpSocket::bind(("127.0.0.1", 0))
        {
            if let Ok(addr) = sock.local_addr() {
                let seq = self.tcp_seq;
                let ip = addr.ip().to_string();
                let time = WireTime::now();
                if encode_udp_description(&mut self.tx, &ip, addr.port(), time, seq).is_ok() {
                    self.tcp_seq += 1;
                }
            }
            self.udp_in = Some(sock);
        }
        for (id, name) in senders.iter().enumerate() {
            self.describe(SENDER_DESCRIPTION, id as i32, name);
        }
        for (id, name) in TYPES.iter().enumerate() {
            self.describe(TYPE_DESCRIPTION, id as i32, name);
        }
    }

    /// Reads and handles what the client sent; returns the sender names it
    /// described.
    fn read(&mut self, senders: &[String]) -> Vec<String> {
        let mut described = Vec::new();
        let mut buf = [0u8; 4096];
        loop {
            match self.tcp.read(&mut buf) {
                Ok(0) => {
                    self.dead = true;
                    break;
                }
                Ok(n) => self.decoder.push(&buf[..n]),
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => {
                    self.dead = true;
                    break;
                }
            }
        }
        while let Some(item) = self.decoder.next_item() {
            match item {
                Ok(StreamItem::Cookie(_)) => self.finish_setup(senders),
                Ok(StreamItem::Message(m)) => {
                    if m.header.msg_type == SENDER_DESCRIPTION
                        && let Ok(name) = decode_name_description(&m.payload)
                    {
                        described.push(name);
                    }
                    self.handle(m, senders);
                }
                // A bad cookie or a lost framing ends the connection, as in
                // the reference.
                Err(_) => self.dead = true,
            }
        }
        if !self.connected && self.since.elapsed() > COOKIE_TIMEOUT {
            self.dead = true;
        }
        if let Some(u) = &self.udp_in {
            // Lossy messages from the client: none are expected; drain them.
            let _ = u.set_nonblocking(true);
            while u.recv(&mut buf).is_ok() {}
        }
        described
    }

    fn handle(&mut self, m: Message, senders: &[String]) {
        let (sender, t) = (m.header.sender, m.header.msg_type);
        match t {
            SENDER_DESCRIPTION | TYPE_DESCRIPTION => {
                if let Ok(name) = decode_name_description(&m.payload) {
                    let map = if t == SENDER_DESCRIPTION {
                        &mut self.remote_senders
                    } else {
                        &mut self.remote_types
                    };
                    map.insert(sender, name);
                }
            }
            // Only a client that asked by UDP gets the lossy channel.
            UDP_DESCRIPTION if self.callback.is_some() => {
                if let Ok((host, port)) = decode_udp_description(&m) {
                    let sock = UdpSocket::bind(("0.0.0.0", 0))
                        .and_then(|s| s.connect((host.as_str(), port)).map(|()| s));
                    self.udp_out = sock.ok();
                }
            }
            _ if t >= 0 => {
                let is_ping = self.remote_types.get(&t).is_some_and(|n| n == PING_TYPE);
                let ours = self
                    .remote_senders
                    .get(&sender)
                    .and_then(|n| senders.iter().position(|s| s == n));
                if let (true, Some(id)) = (is_ping, ours) {
                    self.send_tcp(id as i32, PONG_ID, &[]);
                }
            }
            _ => {}
        }
    }

    /// Sends the reports: by UDP in datagrams of at most 1472 bytes when
    /// the client set up the lossy channel, otherwise on TCP.
    fn send_reports(&mut self, reports: &[(i32, PosQuat)], time: WireTime) {
        if let Some(udp) = &self.udp_out {
            let mut dg = Vec::with_capacity(MAX_DATAGRAM_LEN);
            for (sender, r) in reports {
                let mut one = Vec::with_capacity(88);
                let seq = self.udp_seq;
                if encode_message(&mut one, time, *sender, POS_QUAT_ID, seq, &r.encode()).is_err() {
                    continue;
                }
                self.udp_seq += 1;
                if dg.len() + one.len() > MAX_DATAGRAM_LEN {
                    let _ = udp.send(&dg);
                    dg.clear();
                }
                dg.extend_from_slice(&one);
            }
            if !dg.is_empty() {
                let _ = udp.send(&dg);
            }
        } else {
            for (sender, r) in reports {
                let seq = self.tcp_seq;
                if encode_message(&mut self.tx, time, *sender, POS_QUAT_ID, seq, &r.encode())
                    .is_ok()
                {
                    self.tcp_seq += 1;
                }
            }
            self.flush();
        }
    }
}

#[derive(Debug)]
struct State {
    senders: Vec<String>,
    peers: Vec<Peer>,
}

#[derive(Debug)]
struct Shared {
    stop: AtomicBool,
    state: Mutex<State>,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// The server; [`VrpnServer::stop`] or drop closes its sockets and every
/// connection.
#[derive(Debug)]
pub struct VrpnServer {
    port: u16,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl VrpnServer {
    /// Binds TCP and UDP on 127.0.0.1:`port` (0 = an ephemeral port free for
    /// both) and describes `trackers` (more are added as
    /// [`VrpnServer::publish`] meets new names).
    pub fn bind<S: Into<String>>(
        port: u16,
        trackers: impl IntoIterator<Item = S>,
    ) -> Result<Self, VrpnServerError> {
        let mut senders = vec![CONTROL_SENDER.to_string()];
        for t in trackers {
            let t = t.into();
            check_name(&t)?;
            if !senders.contains(&t) {
                senders.push(t);
            }
        }
        let (listener, udp) = bind_pair(port)?;
        let port = listener
            .local_addr()
            .map_err(|source| VrpnServerError::Io {
                context: "local address".into(),
                source,
            })?
            .port();
        let shared = Arc::new(Shared {
            stop: AtomicBool::new(false),
            state: Mutex::new(State {
                senders,
                peers: Vec::new(),
            }),
        });
        let s = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name(format!("vrpn-server-{port}"))
            .spawn(move || serve(&s, listener, udp))
            .map_err(|source| VrpnServerError::Io {
                context: "spawning".into(),
                source,
            })?;
        Ok(Self {
            port,
            shared,
            thread: Some(thread),
        })
    }

    /// The port, TCP and UDP.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Clients past the cookie exchange.
    pub fn clients(&self) -> usize {
        self.shared
            .lock()
            .peers
            .iter()
            .filter(|p| p.connected && !p.dead)
            .count()
    }

    /// Clients whose reports go over UDP.
    pub fn udp_clients(&self) -> usize {
        self.shared
            .lock()
            .peers
            .iter()
            .filter(|p| p.udp_out.is_some() && !p.dead)
            .count()
    }

    /// Sends one `Pos_Quat` (sensor 0) per tracked body to every connected
    /// client; an untracked body gets no report. Returns the clients sent to.
    pub fn publish(&self, bodies: &[ServedBody]) -> usize {
        let mut st = self.shared.lock();
        let st = &mut *st;
        let mut reports = Vec::with_capacity(bodies.len());
        for b in bodies {
            let id = match st.senders.iter().position(|s| *s == b.name) {
                Some(id) => id,
                None => {
                    if check_name(&b.name).is_err() {
                        continue;
                    }
                    st.senders.push(b.name.clone());
                    let id = st.senders.len() - 1;
                    for p in st.peers.iter_mut().filter(|p| p.connected) {
                        p.describe(SENDER_DESCRIPTION, id as i32, &b.name);
                    }
                    id
                }
            };
            if b.tracked {
                let r = PosQuat {
                    sensor: 0,
                    position: b.position_m,
                    quat_xyzw: b.quat_xyzw,
                };
                reports.push((id as i32, r));
            }
        }
        let time = WireTime::now();
        let mut sent = 0;
        for p in st.peers.iter_mut().filter(|p| p.connected && !p.dead) {
            p.send_reports(&reports, time);
            p.flush();
            sent += 1;
        }
        sent
    }

    /// Closes the listener, the UDP socket and every connection.
    pub fn stop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.shared.lock().peers.clear();
    }
}

impl Drop for VrpnServer {
    fn drop(&mut self) {
        self.stop();
    }
}

fn check_name(name: &str) -> Result<(), VrpnServerError> {
    encode_name_description(
        &mut Vec::new(),
        SENDER_DESCRIPTION,
        0,
        name,
        WireTime::default(),
        0,
    )
    .map_err(|source| VrpnServerError::BadName {
        name: name.to_string(),
        source,
    })
}

fn bind_pair(port: u16) -> Result<(TcpListener, UdpSocket), VrpnServerError> {
    let io = |context: String| move |source| VrpnServerError::Io { context, source };
    let mut last = None;
    for _ in 0..20 {
        let listener =
            TcpListener::bind(("127.0.0.1", port)).map_err(io(format!("binding TCP {port}")))?;
        let p = listener
            .local_addr()
            .map_err(io("local address".into()))?
            .port();
        match UdpSocket::bind(("127.0.0.1", p)) {
            Ok(udp) => {
                listener
                    .set_nonblocking(true)
                    .map_err(io("configuring TCP".into()))?;
                udp.set_read_timeout(Some(Duration::from_millis(2)))
                    .map_err(io("configuring UDP".into()))?;
                return Ok((listener, udp));
            }
            // An ephemeral TCP port whose UDP twin is taken: try another.
            Err(e) if port == 0 => last = Some(e),
            Err(e) => return Err(io(format!("binding UDP {p}"))(e)),
        }
    }
    let e = last.unwrap_or_else(|| std::io::Error::other("no free port pair"));
    Err(io("binding UDP".into())(e))
}

/// The server's loop: accept, answer connection requests, serve clients.
fn serve(shared: &Shared, listener: TcpListener, udp: UdpSocket) {
    let mut buf = [0u8; 256];
    while !shared.stop.load(Ordering::SeqCst) {
        let mut new_peers = Vec::new();
        while let Ok((s, _)) = listener.accept() {
            new_peers.push(Peer::new(s, None));
        }
        // Waits here (the socket's short timeout) when nothing comes.
        if let Ok((n, _from)) = udp.recv_from(&mut buf)
            && let Ok((host, port)) = decode_connection_request(&buf[..n])
        {
            let target = (host.as_str(), port)
                .to_socket_addrs()
                .ok()
                .and_then(|mut a| a.next());
            let known = |t: SocketAddr| shared.lock().peers.iter().any(|p| p.callback == Some(t));
            if let Some(t) = target.filter(|t| !known(*t))
                && let Ok(s) = TcpStream::connect_timeout(&t, Duration::from_millis(500))
            {
                new_peers.push(Peer::new(s, Some(t)));
            }
        }
        let mut st = shared.lock();
        let st = &mut *st;
        st.peers.append(&mut new_peers);
        let mut described = Vec::new();
        for p in &mut st.peers {
            described.extend(p.read(&st.senders));
        }
        // As the reference: a sender name a client describes is registered
        // here too, and described to every client.
        for name in described {
            if !st.senders.contains(&name) {
                st.senders.push(name.clone());
                let id = st.senders.len() as i32 - 1;
                for p in st.peers.iter_mut().filter(|p| p.connected) {
                    p.describe(SENDER_DESCRIPTION, id, &name);
                }
            }
        }
        for p in &mut st.peers {
            p.flush();
        }
        st.peers.retain(|p| !p.dead);
    }
}
