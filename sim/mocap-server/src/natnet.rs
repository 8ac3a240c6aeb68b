//! A NatNet server emulating Motive on localhost.
//!
//! The command socket answers `NAT_CONNECT` with `NAT_SERVERINFO`,
//! `NAT_REQUEST_MODELDEF` with `NAT_MODELDEF` (rigid bodies with ids 1..n in
//! the order their names became known), takes `NAT_KEEPALIVE`, and answers
//! anything else with `NAT_UNRECOGNIZED_REQUEST`. [`NatNetServer::publish`]
//! sends one `NAT_FRAMEOFDATA` to every client that connected (unicast, from
//! the command socket, as Motive does) or to the multicast group and data
//! port. Dropping the server closes its sockets.

use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use uam_mocap_proto::natnet::{
    FRAME_MODELS_CHANGED, FrameOfData, Message, NAT_UNRECOGNIZED_REQUEST, RIGID_BODY_TRACKED,
    RigidBodyData, RigidBodyDescription, ServerConnection, ServerInfo, Version, decode,
    encode_empty, encode_frame, encode_model_defs, encode_server_info,
};

use crate::ServedBody;

/// Ticks per second of the emulated high-resolution clock.
pub const CLOCK_HZ: u64 = 1_000_000_000;
/// Mean marker error reported for tracked bodies, m.
pub const TRACKED_MEAN_ERROR_M: f32 = 0.000_2;

/// Why the server could not start or send.
#[derive(Debug, thiserror::Error)]
pub enum NatNetServerError {
    /// A socket operation failed.
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A frame or model definition could not be encoded.
    #[error("encoding: {0}")]
    Encode(#[from] uam_mocap_proto::natnet::EncodeError),
}

fn io_err(context: String) -> impl FnOnce(std::io::Error) -> NatNetServerError {
    move |source| NatNetServerError::Io { context, source }
}

/// How the emulated Motive runs.
#[derive(Debug, Clone, PartialEq)]
pub struct NatNetServerConfig {
    /// Address to bind (loopback by default).
    pub bind_ip: Ipv4Addr,
    /// Command port; 0 picks a free one ([`NatNetServer::command_port`]).
    pub command_port: u16,
    /// Data port: announced in the server info, target of multicast frames.
    pub data_port: u16,
    /// Multicast group; `None` streams unicast to connected clients.
    pub multicast_group: Option<Ipv4Addr>,
    /// NatNet version of the stream (4.1 by default; 3.0 to 4.1).
    pub version: Version,
    /// Rigid-body names known from the start (ids 1..n).
    pub bodies: Vec<String>,
    /// Emulated time from camera mid-exposure to transmission.
    pub system_latency: Duration,
}

impl Default for NatNetServerConfig {
    fn default() -> Self {
        NatNetServerConfig {
            bind_ip: Ipv4Addr::LOCALHOST,
            command_port: 0,
            data_port: 1511,
            multicast_group: None,
            version: Version::V4_1,
            bodies: Vec::new(),
            system_latency: Duration::from_millis(5),
        }
    }
}

#[derive(Debug, Default)]
struct State {
    clients: Vec<SocketAddr>,
    names: Vec<String>,
    /// Last tracked pose per body (index = id - 1).
    last_pose: Vec<Option<([f32; 3], [f32; 4])>>,
    frame: i32,
    models_changed: bool,
}

#[derive(Debug)]
struct Shared {
    cfg: NatNetServerConfig,
    cmd: UdpSocket,
    data: Option<UdpSocket>,
    state: Mutex<State>,
    start: Instant,
    modeldef_requests: AtomicU64,
}

impl Shared {
    fn state(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Emulated high-resolution clock, ticks (starts at one second so that
    /// times before the start stay positive).
    fn ticks(&self) -> u64 {
        let ns = u64::try_from(self.start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        CLOCK_HZ.saturating_add(ns)
    }

    fn server_info(&self) -> ServerInfo {
        ServerInfo {
            app_name: "Motive".into(),
            app_version: [3, 1, 0, 0],
            natnet_version: self.cfg.version,
            connection: Some(ServerConnection {
                clock_frequency_hz: CLOCK_HZ,
                data_port: self.cfg.data_port,
                multicast: self.cfg.multicast_group.is_some(),
                multicast_group: self.cfg.multicast_group.unwrap_or(Ipv4Addr::UNSPECIFIED),
            }),
        }
    }

    fn model_defs(&self) -> Result<Vec<u8>, NatNetServerError> {
        let bodies: Vec<RigidBodyDescription> = {
            let st = self.state();
            st.names
                .iter()
                .enumerate()
                .map(|(i, name)| RigidBodyDescription {
                    name: name.clone(),
                    id: body_id(i),
                    parent_id: -1,
                    offset_m: [0.0; 3],
                    markers: Vec::new(),
                })
                .collect()
        };
        Ok(encode_model_defs(&bodies, self.cfg.version)?)
    }

    /// Answers one command datagram.
    fn answer(&self, datagram: &[u8], from: SocketAddr) {
        let reply = match decode(datagram, self.cfg.version) {
            Ok(Message::Connect(_)) => {
                let mut st = self.state();
                if !st.clients.contains(&from) {
                    st.clients.push(from);
                }
                Some(encode_server_info(&self.server_info()))
            }
            Ok(Message::RequestModelDef) => {
                self.modeldef_requests.fetch_add(1, Ordering::Relaxed);
                self.model_defs().ok()
            }
            Ok(Message::KeepAlive) => None,
            _ => Some(encode_empty(NAT_UNRECOGNIZED_REQUEST)),
        };
        if let Some(reply) = reply {
            // A client that went away is not the server's problem.
            let _ = self.cmd.send_to(&reply, from);
        }
    }
}

fn body_id(index: usize) -> i32 {
    i32::try_from(index + 1).unwrap_or(i32::MAX)
}

/// The emulated Motive (see the module docs).
#[derive(Debug)]
pub struct NatNetServer {
    shared: Arc<Shared>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    command_port: u16,
}

impl NatNetServer {
    /// Binds the command socket (and for multicast a sending socket with
    /// loopback enabled on `bind_ip`) and starts answering commands.
    pub fn bind(cfg: NatNetServerConfig) -> Result<Self, NatNetServerError> {
        let addr = SocketAddrV4::new(cfg.bind_ip, cfg.command_port);
        let cmd =
            UdpSocket::bind(addr).map_err(io_err(format!("binding NatNet command {addr}")))?;
        let command_port = cmd
            .local_addr()
            .map_err(io_err("reading the command port".into()))?
            .port();
        cmd.set_read_timeout(Some(Duration::from_millis(20)))
            .map_err(io_err("setting the command read timeout".into()))?;
        let data = match cfg.multicast_group {
            Some(group) => Some(multicast_sender(cfg.bind_ip, group)?),
            None => None,
        };
        let n = cfg.bodies.len();
        let state = State {
            names: cfg.bodies.clone(),
            last_pose: vec![None; n],
            ..State::default()
        };
        let shared = Arc::new(Shared {
            cfg,
            cmd,
            data,
            state: Mutex::new(state),
            start: Instant::now(),
            modeldef_requests: AtomicU64::new(0),
        });
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let shared = Arc::clone(&shared);
            let stop = Arc::clone(&stop);
            std::thread::Builder::new()
                .name("natnet-server".into())
                .spawn(move || {
                    let mut buf = vec![0u8; 65_536];
                    while !stop.load(Ordering::Relaxed) {
                        if let Ok((n, from)) = shared.cmd.recv_from(&mut buf) {
                            shared.answer(&buf[..n], from);
                        }
                    }
                })
                .map_err(io_err("starting the NatNet command thread".into()))?
        };
        Ok(NatNetServer {
            shared,
            stop,
            thread: Some(thread),
            command_port,
        })
    }

    /// The bound command port.
    pub fn command_port(&self) -> u16 {
        self.command_port
    }

    /// Number of `NAT_REQUEST_MODELDEF` received.
    pub fn modeldef_requests(&self) -> u64 {
        self.shared.modeldef_requests.load(Ordering::Relaxed)
    }

    /// Addresses of the unicast clients that sent `NAT_CONNECT`.
    pub fn clients(&self) -> Vec<SocketAddr> {
        self.shared.state().clients.clone()
    }

    /// Sends one frame with these bodies. A name not yet known gets the next
    /// id and the frame says the tracked models changed. A body with
    /// `tracked = false` goes out as Motive sends a lost body: tracking-valid
    /// bit clear, mean error 0, and the last tracked pose (zero position and
    /// identity orientation if it was never tracked).
    pub fn publish(&self, bodies: &[ServedBody]) -> Result<(), NatNetServerError> {
        let sh = &self.shared;
        let (frame, clients) = {
            let mut st = sh.state();
            st.frame = st.frame.wrapping_add(1);
            let mut rigid_bodies = Vec::with_capacity(bodies.len());
            for b in bodies {
                let index = match st.names.iter().position(|n| *n == b.name) {
                    Some(i) => i,
                    None => {
                        st.names.push(b.name.clone());
                        st.last_pose.push(None);
                        st.models_changed = true;
                        st.names.len() - 1
                    }
                };
                let data = if b.tracked {
                    let pose = (
                        b.position_m.map(|x| x as f32),
                        b.quat_xyzw.map(|x| x as f32),
                    );
                    st.last_pose[index] = Some(pose);
                    RigidBodyData {
                        id: body_id(index),
                        position_m: pose.0,
                        quat_xyzw: pose.1,
                        mean_error_m: TRACKED_MEAN_ERROR_M,
                        params: RIGID_BODY_TRACKED,
                    }
                } else {
                    let (p, q) = st.last_pose[index].unwrap_or(([0.0; 3], [0.0, 0.0, 0.0, 1.0]));
                    RigidBodyData {
                        id: body_id(index),
                        position_m: p,
                        quat_xyzw: q,
                        mean_error_m: 0.0,
                        params: 0,
                    }
                };
                rigid_bodies.push(data);
            }
            let params = if std::mem::take(&mut st.models_changed) {
                FRAME_MODELS_CHANGED
            } else {
                0
            };
            let now = sh.ticks();
            let latency = u64::try_from(sh.cfg.system_latency.as_nanos()).unwrap_or(u64::MAX)
                * (CLOCK_HZ / 1_000_000_000);
            let frame = FrameOfData {
                frame_number: st.frame,
                rigid_bodies,
                timestamp_s: sh.start.elapsed().as_secs_f64(),
                camera_mid_exposure: now.saturating_sub(latency),
                camera_data_received: now.saturating_sub(latency / 2),
                transmit: now,
                params,
                ..FrameOfData::default()
            };
            (frame, st.clients.clone())
        };
        let bytes = encode_frame(&frame, sh.cfg.version)?;
        match (&sh.data, sh.cfg.multicast_group) {
            (Some(data), Some(group)) => {
                let to = SocketAddrV4::new(group, sh.cfg.data_port);
                data.send_to(&bytes, to)
                    .map_err(io_err(format!("sending a NatNet frame to {to}")))?;
            }
            _ => {
                for c in clients {
                    // A client that went away is not the server's problem.
                    let _ = sh.cmd.send_to(&bytes, c);
                }
            }
        }
        Ok(())
    }
}

/// A socket sending to `group` from `iface` with loopback on (so that
/// clients on the same host receive), TTL 1.
fn multicast_sender(iface: Ipv4Addr, group: Ipv4Addr) -> Result<UdpSocket, NatNetServerError> {
    use socket2::{Domain, Protocol, Socket, Type};
    let ctx = format!("setting up NatNet multicast to {group} on {iface}");
    let s =
        Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP)).map_err(io_err(ctx.clone()))?;
    s.bind(&SocketAddrV4::new(iface, 0).into())
        .map_err(io_err(ctx.clone()))?;
    s.set_multicast_if_v4(&iface).map_err(io_err(ctx.clone()))?;
    s.set_multicast_loop_v4(true).map_err(io_err(ctx.clone()))?;
    s.set_multicast_ttl_v4(1).map_err(io_err(ctx))?;
    Ok(s.into())
}

impl Drop for NatNetServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
