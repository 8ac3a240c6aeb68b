//! The blocking NatNet client.

use std::collections::{HashMap, HashSet};
use std::io::ErrorKind;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

use super::codec::{
    ConnectRequest, FRAME_MODELS_CHANGED, FrameOfData, Message, ModelDefinitions, NAT_FRAMEOFDATA,
    NAT_KEEPALIVE, NAT_REQUEST_MODELDEF, ServerInfo, Version, decode, decode_frame_into,
    empty_packet, encode_connect, split_packet,
};
use crate::{BodySample, ClientError, ClientStats, MocapClient};

/// Largest datagram the client reads.
const MAX_DATAGRAM: usize = 65_536;
/// How often `NAT_CONNECT` and `NAT_REQUEST_MODELDEF` are sent again while
/// waiting for their answers.
const RETRY: Duration = Duration::from_millis(250);

/// Where and how to connect.
#[derive(Debug, Clone, PartialEq)]
pub struct NatNetConfig {
    /// Server host name or address.
    pub server: String,
    /// Server command port (Motive: 1510).
    pub command_port: u16,
    /// Data port for multicast (Motive: 1511).
    pub data_port: u16,
    /// Multicast group; empty for unicast (Motive's default group is
    /// 239.255.42.99).
    pub multicast_group: String,
    /// Local interface address to bind and to join the group on.
    pub local_interface: Ipv4Addr,
    /// Rigid-body names to watch; [`BodySample::body`] indexes this list.
    pub bodies: Vec<String>,
    /// How long to wait for the server description and the model
    /// definitions when connecting.
    pub connect_timeout: Duration,
    /// Silence after which [`MocapClient::poll`] fails with
    /// [`ClientError::Silent`].
    pub silence_timeout: Duration,
    /// Interval of `NAT_KEEPALIVE` in unicast.
    pub keepalive_interval: Duration,
    /// Least interval between two requests of model definitions when frames
    /// name unknown ids.
    pub modeldef_min_interval: Duration,
}

impl Default for NatNetConfig {
    fn default() -> Self {
        NatNetConfig {
            server: "127.0.0.1".into(),
            command_port: 1510,
            data_port: 1511,
            multicast_group: String::new(),
            local_interface: Ipv4Addr::UNSPECIFIED,
            bodies: Vec::new(),
            connect_timeout: Duration::from_secs(2),
            silence_timeout: Duration::from_secs(1),
            keepalive_interval: Duration::from_millis(500),
            modeldef_min_interval: Duration::from_millis(500),
        }
    }
}

/// A connected NatNet client (see the module docs for the transport).
#[derive(Debug)]
pub struct NatNetClient {
    cfg: NatNetConfig,
    /// Sends commands; in unicast also receives the frames.
    cmd: UdpSocket,
    /// Multicast data socket.
    data: Option<UdpSocket>,
    server: SocketAddr,
    server_name: String,
    info: ServerInfo,
    version: Version,
    /// Streaming id → index in `cfg.bodies`.
    ids: HashMap<i32, usize>,
    /// Every rigid-body id of the last model definitions.
    known_ids: HashSet<i32>,
    modeldef_pending: bool,
    last_modeldef_request: Instant,
    last_keepalive: Instant,
    last_heard: Instant,
    stats: ClientStats,
    buf: Vec<u8>,
    /// The last frame received, decoded in place.
    frame: FrameOfData,
}

/// What one received datagram was.
enum Received {
    /// Nothing, or a datagram that did not decode.
    Nothing,
    /// A frame of data, decoded into [`NatNetClient::frame`].
    Frame,
    /// Another message.
    Other(Message),
}

fn io_err(context: String) -> impl FnOnce(std::io::Error) -> ClientError {
    move |source| ClientError::Io { context, source }
}

impl NatNetClient {
    /// Connects: sends `NAT_CONNECT` to the command port until
    /// `NAT_SERVERINFO` arrives, then requests the model definitions and maps
    /// the watched names to streaming ids. Fails with
    /// [`ClientError::Silent`] naming the server when it does not answer
    /// within `connect_timeout`, and with [`ClientError::UnknownBody`] when
    /// it has no rigid body of a watched name.
    pub fn connect(cfg: NatNetConfig) -> Result<Self, ClientError> {
        let server_name = format!("{}:{}", cfg.server, cfg.command_port);
        let server = (cfg.server.as_str(), cfg.command_port)
            .to_socket_addrs()
            .map_err(io_err(format!("resolving NatNet server {server_name}")))?
            .find(SocketAddr::is_ipv4)
            .ok_or_else(|| {
                ClientError::Protocol(format!("NatNet server {server_name} has no IPv4 address"))
            })?;
        let cmd =
            UdpSocket::bind(SocketAddrV4::new(cfg.local_interface, 0)).map_err(io_err(format!(
                "binding the NatNet command socket on {}",
                cfg.local_interface
            )))?;
        let data = if cfg.multicast_group.is_empty() {
            None
        } else {
            Some(multicast_socket(&cfg)?)
        };
        let now = Instant::now();
        let mut client = NatNetClient {
            cmd,
            data,
            server,
            server_name,
            info: ServerInfo {
                app_name: String::new(),
                app_version: [0; 4],
                natnet_version: Version::default(),
                connection: None,
            },
            version: Version::default(),
            ids: HashMap::new(),
            known_ids: HashSet::new(),
            modeldef_pending: false,
            last_modeldef_request: now,
            last_keepalive: now,
            last_heard: now,
            stats: ClientStats::default(),
            buf: vec![0; MAX_DATAGRAM],
            frame: FrameOfData::default(),
            cfg,
        };
        client.handshake()?;
        Ok(client)
    }

    /// The server's description.
    pub fn server_info(&self) -> &ServerInfo {
        &self.info
    }

    /// Local address of the command socket (where unicast frames arrive).
    pub fn local_addr(&self) -> Result<SocketAddr, ClientError> {
        self.cmd
            .local_addr()
            .map_err(io_err("reading the NatNet command socket address".into()))
    }

    fn send(&self, packet: &[u8]) -> Result<(), ClientError> {
        self.cmd
            .send_to(packet, self.server)
            .map(|_| ())
            .map_err(|source| ClientError::Io {
                context: format!("sending to NatNet server {}", self.server_name),
                source,
            })
    }

    fn request_model_defs(&mut self) -> Result<(), ClientError> {
        self.send(&empty_packet(NAT_REQUEST_MODELDEF))?;
        self.modeldef_pending = true;
        self.last_modeldef_request = Instant::now();
        Ok(())
    }

    fn handshake(&mut self) -> Result<(), ClientError> {
        let connect = encode_connect(&ConnectRequest {
            app_name: "uam-mocap-proto".into(),
            app_version: [0, 1, 0, 0],
            natnet_version: Version::V4_1.0,
            subscribed_data_only: false,
            bitstream_version: [0; 4],
        });
        let start = Instant::now();
        let deadline = start + self.cfg.connect_timeout;
        let silent = |start: Instant, name: &str| ClientError::Silent {
            addr: format!("NatNet server {name}"),
            silent: start.elapsed(),
        };
        // 1. NAT_CONNECT until NAT_SERVERINFO.
        let mut next_send = start;
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Err(silent(start, &self.server_name));
            }
            if now >= next_send {
                self.send(&connect)?;
                next_send = now + RETRY;
            }
            let wait = next_send.min(deadline) - now;
            if let Received::Other(Message::ServerInfo(info)) = self.recv_cmd(wait)? {
                if !info.natnet_version.is_supported() {
                    return Err(ClientError::Protocol(format!(
                        "NatNet server {} streams NatNet {}; 3.0 and later are supported",
                        self.server_name, info.natnet_version
                    )));
                }
                self.version = info.natnet_version;
                self.info = info;
                break;
            }
        }
        // 2. NAT_REQUEST_MODELDEF until NAT_MODELDEF.
        let mut next_send = Instant::now();
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Err(silent(start, &self.server_name));
            }
            if now >= next_send {
                self.request_model_defs()?;
                next_send = now + RETRY;
            }
            let wait = next_send.min(deadline) - now;
            if let Received::Other(Message::ModelDef(defs)) = self.recv_cmd(wait)? {
                self.apply_model_defs(&defs)?;
                break;
            }
        }
        let now = Instant::now();
        self.last_heard = now;
        self.last_keepalive = now;
        Ok(())
    }

    /// One datagram from the command socket within `wait`; decode errors
    /// are counted and give [`Received::Nothing`].
    fn recv_cmd(&mut self, wait: Duration) -> Result<Received, ClientError> {
        let wait = wait.max(Duration::from_millis(1));
        self.cmd
            .set_read_timeout(Some(wait))
            .map_err(|source| ClientError::Io {
                context: "setting the NatNet read timeout".into(),
                source,
            })?;
        match self.cmd.recv_from(&mut self.buf) {
            Ok((n, _from)) => Ok(self.decode(n)),
            Err(e) if is_timeout(&e) => Ok(Received::Nothing),
            Err(e) => Err(io_err(format!(
                "receiving from NatNet server {}",
                self.server_name
            ))(e)),
        }
    }

    /// Decodes the first `n` bytes of the receive buffer; a frame of data
    /// goes into `self.frame`, reusing its storage.
    fn decode(&mut self, n: usize) -> Received {
        let datagram = &self.buf[..n];
        let decoded = match split_packet(datagram) {
            Ok((NAT_FRAMEOFDATA, payload)) => {
                decode_frame_into(payload, self.version, &mut self.frame).map(|()| Received::Frame)
            }
            _ => decode(datagram, self.version).map(Received::Other),
        };
        decoded.unwrap_or_else(|_| {
            self.stats.decode_errors += 1;
            Received::Nothing
        })
    }

    fn apply_model_defs(&mut self, defs: &ModelDefinitions) -> Result<(), ClientError> {
        self.modeldef_pending = false;
        let mut ids = HashMap::new();
        for (i, name) in self.cfg.bodies.iter().enumerate() {
            match defs.rigid_bodies.iter().find(|d| &d.name == name) {
                Some(d) => {
                    ids.insert(d.id, i);
                }
                None => {
                    let offered: Vec<&str> =
                        defs.rigid_bodies.iter().map(|d| d.name.as_str()).collect();
                    return Err(ClientError::UnknownBody {
                        name: name.clone(),
                        offered: offered.join(", "),
                    });
                }
            }
        }
        self.ids = ids;
        self.known_ids = defs.rigid_bodies.iter().map(|d| d.id).collect();
        Ok(())
    }

    /// Handles one received datagram; returns whether it was a frame.
    fn handle(&mut self, rx: Received, out: &mut Vec<BodySample>) -> Result<bool, ClientError> {
        let msg = match rx {
            Received::Nothing => return Ok(false),
            Received::Frame => None,
            Received::Other(msg) => Some(msg),
        };
        self.last_heard = Instant::now();
        match msg {
            None => {
                self.handle_frame(out)?;
                Ok(true)
            }
            Some(Message::FrameOfData(f)) => {
                self.frame = f;
                self.handle_frame(out)?;
                Ok(true)
            }
            Some(Message::ModelDef(defs)) => {
                self.apply_model_defs(&defs)?;
                Ok(false)
            }
            Some(Message::ServerInfo(info)) => {
                if info.natnet_version.is_supported() {
                    self.version = info.natnet_version;
                    self.info = info;
                }
                Ok(false)
            }
            Some(_) => Ok(false),
        }
    }

    /// Appends the watched bodies of `self.frame` to `out`, and asks for
    /// the model definitions again when the frame names unknown ids.
    fn handle_frame(&mut self, out: &mut Vec<BodySample>) -> Result<(), ClientError> {
        let f = &self.frame;
        self.stats.frames += 1;
        let clock = self.info.connection.map_or(0, |c| c.clock_frequency_hz);
        let latency = f.system_latency_s(clock);
        let mut unknown = f.params & FRAME_MODELS_CHANGED != 0;
        for b in &f.rigid_bodies {
            unknown |= !self.known_ids.contains(&b.id);
            let Some(&body) = self.ids.get(&b.id) else {
                continue;
            };
            let tracked = b.tracked();
            if !tracked {
                self.stats.untracked += 1;
            }
            out.push(BodySample {
                body,
                position_m: b.position_m.map(f64::from),
                quat_xyzw: b.quat_xyzw.map(f64::from),
                tracked,
                mean_error_m: Some(f64::from(b.mean_error_m)),
                system_latency_s: latency,
                frame: u64::try_from(f.frame_number).ok(),
            });
        }
        if unknown && self.last_modeldef_request.elapsed() >= self.cfg.modeldef_min_interval {
            self.request_model_defs()?;
        }
        Ok(())
    }
}

fn is_timeout(e: &std::io::Error) -> bool {
    matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut)
}

/// The multicast data socket: SO_REUSEADDR (several clients on one host),
/// bound to the data port, member of the group on the local interface.
fn multicast_socket(cfg: &NatNetConfig) -> Result<UdpSocket, ClientError> {
    use socket2::{Domain, Protocol, Socket, Type};
    let group: Ipv4Addr = cfg.multicast_group.parse().map_err(|_| {
        ClientError::Protocol(format!(
            "multicast group {:?} is not an IPv4 address",
            cfg.multicast_group
        ))
    })?;
    if !group.is_multicast() {
        return Err(ClientError::Protocol(format!(
            "{group} is not a multicast address"
        )));
    }
    let ctx = format!("joining NatNet multicast {group}:{}", cfg.data_port);
    let s =
        Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP)).map_err(io_err(ctx.clone()))?;
    s.set_reuse_address(true).map_err(io_err(ctx.clone()))?;
    // Binding the group address keeps other traffic to the port out (Linux);
    // elsewhere bind the wildcard address.
    let bind_ip = if cfg!(unix) {
        group
    } else {
        Ipv4Addr::UNSPECIFIED
    };
    s.bind(&SocketAddrV4::new(bind_ip, cfg.data_port).into())
        .map_err(io_err(ctx.clone()))?;
    s.join_multicast_v4(&group, &cfg.local_interface)
        .map_err(io_err(ctx))?;
    Ok(s.into())
}

impl MocapClient for NatNetClient {
    fn poll(&mut self, timeout: Duration, out: &mut Vec<BodySample>) -> Result<(), ClientError> {
        let deadline = Instant::now() + timeout;
        loop {
            let now = Instant::now();
            if now.duration_since(self.last_heard) > self.cfg.silence_timeout {
                return Err(ClientError::Silent {
                    addr: format!("NatNet server {}", self.server_name),
                    silent: now.duration_since(self.last_heard),
                });
            }
            if self.data.is_none()
                && now.duration_since(self.last_keepalive) >= self.cfg.keepalive_interval
            {
                self.send(&empty_packet(NAT_KEEPALIVE))?;
                self.last_keepalive = now;
            }
            if now >= deadline {
                return Ok(());
            }
            // Wake for the next keepalive and the silence limit.
            let mut wait = deadline - now;
            let silent_at = self.last_heard + self.cfg.silence_timeout;
            wait = wait.min(silent_at.saturating_duration_since(now) + Duration::from_millis(1));
            if self.data.is_none() {
                let ka = self.last_keepalive + self.cfg.keepalive_interval;
                wait = wait.min(ka.saturating_duration_since(now));
            }
            let msg = if self.data.is_some() {
                // Model definitions come back on the command socket: look
                // there without waiting, and wait on the data socket in
                // short slices while an answer is due.
                if self.modeldef_pending {
                    let rx = self.recv_cmd(Duration::from_millis(1))?;
                    self.handle(rx, out)?;
                    wait = wait.min(Duration::from_millis(20));
                }
                self.recv_data(wait)?
            } else {
                self.recv_cmd(wait)?
            };
            if self.handle(msg, out)? {
                return Ok(());
            }
        }
    }

    fn stats(&self) -> ClientStats {
        self.stats
    }
}

impl NatNetClient {
    fn recv_data(&mut self, wait: Duration) -> Result<Received, ClientError> {
        let Some(sock) = self.data.as_ref() else {
            return Ok(Received::Nothing);
        };
        let wait = wait.max(Duration::from_millis(1));
        sock.set_read_timeout(Some(wait))
            .map_err(|source| ClientError::Io {
                context: "setting the NatNet read timeout".into(),
                source,
            })?;
        match sock.recv_from(&mut self.buf) {
            Ok((n, _from)) => Ok(self.decode(n)),
            Err(e) if is_timeout(&e) => Ok(Received::Nothing),
            Err(e) => Err(io_err(format!(
                "receiving NatNet multicast {}:{}",
                self.cfg.multicast_group, self.cfg.data_port
            ))(e)),
        }
    }
}
