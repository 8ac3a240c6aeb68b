//! The WebSocket server: a thread accepting connections and a thread per
//! client, fed by [`Server::send`] through a bounded queue per client.
//!
//! [`Server::send`] never waits: a client whose queue is full (a slow link,
//! a stalled browser tab) loses the message, and the loss is counted
//! ([`Server::dropped`]). Each client's socket also has a bounded write
//! buffer; what does not fit is dropped and counted the same way. Memory is
//! therefore bounded by [`QUEUE`] frames plus [`MAX_WRITE_BUFFER`] bytes
//! per client, whatever the stack publishes.

use std::collections::HashMap;
use std::collections::hash_map::Entry;
use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Error as WsError, Message, WebSocket};

use crate::protocol::{self, Channel, ClientOp, Level};

/// Frames a client's queue holds before messages for it are dropped.
pub const QUEUE: usize = 1024;

/// Bytes a client's socket write buffer may hold.
pub const MAX_WRITE_BUFFER: usize = 16 << 20;

/// The longest a connection may take for its WebSocket handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);

/// How often a client thread looks at its socket when nothing is queued.
const CLIENT_POLL: Duration = Duration::from_millis(10);

/// What a client thread and [`Server::send`] share.
struct Client {
    /// Channel id → the client's subscription id.
    subs: Mutex<HashMap<u32, u32>>,
    tx: SyncSender<Vec<u8>>,
}

/// Counters of a server.
#[derive(Debug, Default)]
struct Counts {
    sent: AtomicU64,
    dropped: AtomicU64,
    refused: AtomicU64,
    clients: AtomicU64,
}

struct Shared {
    channels: Vec<Channel>,
    server_info: String,
    advertise: String,
    clients: Mutex<Vec<Arc<Client>>>,
    counts: Counts,
    stop: AtomicBool,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// A running Foxglove WebSocket server with a fixed set of channels.
pub struct Server {
    addr: SocketAddr,
    shared: Arc<Shared>,
    accept: Option<JoinHandle<()>>,
}

impl Server {
    /// Listens on `addr` (port 0: any free port) and starts accepting
    /// clients; each is told `serverInfo` (with `name` and `ipc_prefix`)
    /// and the `channels`.
    pub fn bind(
        addr: SocketAddr,
        name: &str,
        ipc_prefix: &str,
        channels: Vec<Channel>,
    ) -> std::io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        let addr = listener.local_addr()?;
        let session = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos())
            .to_string();
        let shared = Arc::new(Shared {
            server_info: protocol::server_info(name, ipc_prefix, &session),
            advertise: protocol::advertise(&channels),
            channels,
            clients: Mutex::new(Vec::new()),
            counts: Counts::default(),
            stop: AtomicBool::new(false),
        });
        let s = Arc::clone(&shared);
        let accept = std::thread::Builder::new()
            .name("view-accept".into())
            .spawn(move || accept_loop(listener, s))?;
        Ok(Server {
            addr,
            shared,
            accept: Some(accept),
        })
    }

    /// The address the server listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The advertised channels.
    pub fn channels(&self) -> &[Channel] {
        &self.shared.channels
    }

    /// Whether any client subscribes to `channel` (so that a message need
    /// not even be serialised when none does).
    pub fn has_subscribers(&self, channel: u32) -> bool {
        lock(&self.shared.clients)
            .iter()
            .any(|c| lock(&c.subs).contains_key(&channel))
    }

    /// Queues `payload`, received at `time_ns` (UTC, ns), for every client
    /// that subscribes to `channel`. Never waits: a full queue drops the
    /// message for that client (counted).
    pub fn send(&self, channel: u32, time_ns: u64, payload: &[u8]) {
        let clients = lock(&self.shared.clients);
        for c in clients.iter() {
            let Some(sub) = lock(&c.subs).get(&channel).copied() else {
                continue;
            };
            match c.tx.try_send(protocol::message_data(sub, time_ns, payload)) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => {
                    self.shared.counts.dropped.fetch_add(1, Ordering::Relaxed);
                }
                Err(TrySendError::Disconnected(_)) => {}
            }
        }
    }

    /// Messages dropped for slow clients so far.
    pub fn dropped(&self) -> u64 {
        self.shared.counts.dropped.load(Ordering::Relaxed)
    }

    /// Messages written to clients' sockets so far.
    pub fn sent(&self) -> u64 {
        self.shared.counts.sent.load(Ordering::Relaxed)
    }

    /// Client requests refused so far (publishing, services, parameters).
    pub fn refused(&self) -> u64 {
        self.shared.counts.refused.load(Ordering::Relaxed)
    }

    /// Clients that connected so far.
    pub fn clients(&self) -> u64 {
        self.shared.counts.clients.load(Ordering::Relaxed)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        // Wakes the blocking accept.
        let _ = TcpStream::connect_timeout(&self.addr, Duration::from_millis(200));
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
    }
}

fn accept_loop(listener: TcpListener, shared: Arc<Shared>) {
    for stream in listener.incoming() {
        if shared.stop.load(Ordering::Relaxed) {
            break;
        }
        let Ok(stream) = stream else { continue };
        let s = Arc::clone(&shared);
        let spawned = std::thread::Builder::new()
            .name("view-client".into())
            .spawn(move || {
                let peer = stream.peer_addr().ok();
                if let Err(e) = serve_client(stream, &s) {
                    tracing::debug!("client {peer:?}: {e}");
                }
            });
        if let Err(e) = spawned {
            tracing::warn!("cannot start a client thread: {e}");
        }
    }
}

/// Accepts the handshake when the client offers [`protocol::SUBPROTOCOL`],
/// and selects it.
#[allow(clippy::result_large_err)] // tungstenite's callback type
fn select_subprotocol(req: &Request, mut resp: Response) -> Result<Response, ErrorResponse> {
    let offered = req
        .headers()
        .get_all("Sec-WebSocket-Protocol")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|p| p.trim() == protocol::SUBPROTOCOL);
    if !offered {
        let mut e = ErrorResponse::new(Some(format!(
            "this server speaks the WebSocket subprotocol {}",
            protocol::SUBPROTOCOL
        )));
        *e.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
        return Err(e);
    }
    resp.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        tungstenite::http::HeaderValue::from_static(protocol::SUBPROTOCOL),
    );
    Ok(resp)
}

/// Removes the client from the server's list when its thread ends.
struct Registered<'a> {
    shared: &'a Shared,
    client: Arc<Client>,
}

impl Drop for Registered<'_> {
    fn drop(&mut self) {
        lock(&self.shared.clients).retain(|c| !Arc::ptr_eq(c, &self.client));
    }
}

fn serve_client(stream: TcpStream, shared: &Shared) -> Result<(), WsError> {
    stream.set_nodelay(true)?;
    stream.set_read_timeout(Some(HANDSHAKE_TIMEOUT))?;
    stream.set_write_timeout(Some(HANDSHAKE_TIMEOUT))?;
    let config = WebSocketConfig::default()
        .max_write_buffer_size(MAX_WRITE_BUFFER)
        .max_message_size(Some(1 << 20))
        .max_frame_size(Some(1 << 20));
    let mut ws = tungstenite::accept_hdr_with_config(stream, select_subprotocol, Some(config))
        .map_err(|e| match e {
            tungstenite::HandshakeError::Failure(e) => e,
            tungstenite::HandshakeError::Interrupted(_) => {
                WsError::Io(std::io::Error::new(ErrorKind::TimedOut, "handshake"))
            }
        })?;
    let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
    let client = Arc::new(Client {
        subs: Mutex::new(HashMap::new()),
        tx,
    });
    ws.send(Message::text(shared.server_info.clone()))?;
    ws.send(Message::text(shared.advertise.clone()))?;
    ws.get_ref().set_nonblocking(true)?;
    lock(&shared.clients).push(Arc::clone(&client));
    let _registered = Registered {
        shared,
        client: Arc::clone(&client),
    };
    shared.counts.clients.fetch_add(1, Ordering::Relaxed);
    client_loop(&mut ws, &rx, &client, shared)
}

/// Whether a tungstenite error only says that the non-blocking socket
/// would block.
fn would_block(e: &WsError) -> bool {
    matches!(e, WsError::Io(io) if io.kind() == ErrorKind::WouldBlock)
}

fn client_loop(
    ws: &mut WebSocket<TcpStream>,
    rx: &Receiver<Vec<u8>>,
    client: &Client,
    shared: &Shared,
) -> Result<(), WsError> {
    let counts = &shared.counts;
    while !shared.stop.load(Ordering::Relaxed) {
        // Outgoing: what is queued, then flush as far as the socket takes.
        let mut first = match rx.recv_timeout(CLIENT_POLL) {
            Ok(f) => Some(f),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => return Ok(()),
        };
        while let Some(frame) = first.take().or_else(|| rx.try_recv().ok()) {
            match ws.write(Message::binary(frame)) {
                Ok(()) => {
                    counts.sent.fetch_add(1, Ordering::Relaxed);
                }
                // Buffered, the socket takes it later.
                Err(e) if would_block(&e) => {
                    counts.sent.fetch_add(1, Ordering::Relaxed);
                }
                Err(WsError::WriteBufferFull(_)) => {
                    counts.dropped.fetch_add(1, Ordering::Relaxed);
                }
                Err(e) => return Err(e),
            }
        }
        match ws.flush() {
            Ok(()) => {}
            Err(e) if would_block(&e) => {}
            Err(WsError::ConnectionClosed | WsError::AlreadyClosed) => return Ok(()),
            Err(e) => return Err(e),
        }
        // Incoming.
        loop {
            match ws.read() {
                Ok(Message::Text(t)) => {
                    let reply = handle(protocol::parse_text(t.as_str()), client, shared);
                    if let Some(r) = reply {
                        queue_status(ws, r)?;
                    }
                }
                Ok(Message::Binary(b)) => {
                    if let Some(r) = handle(protocol::parse_binary(&b), client, shared) {
                        queue_status(ws, r)?;
                    }
                }
                Ok(Message::Close(_)) => {}
                Ok(_) => {}
                Err(e) if would_block(&e) => break,
                Err(WsError::ConnectionClosed | WsError::AlreadyClosed) => return Ok(()),
                Err(e) => return Err(e),
            }
        }
    }
    let _ = ws.close(None);
    let _ = ws.flush();
    Ok(())
}

fn queue_status(ws: &mut WebSocket<TcpStream>, text: String) -> Result<(), WsError> {
    match ws.write(Message::text(text)) {
        Ok(()) => Ok(()),
        Err(e) if would_block(&e) => Ok(()),
        Err(WsError::WriteBufferFull(_)) => Ok(()),
        Err(e) => Err(e),
    }
}

/// Applies a client's request; returns the `status` to answer with, if any.
fn handle(op: ClientOp, client: &Client, shared: &Shared) -> Option<String> {
    match op {
        ClientOp::Subscribe(list) => {
            let mut subs = lock(&client.subs);
            let mut errors = Vec::new();
            for s in list {
                if !shared.channels.iter().any(|c| c.id == s.channel) {
                    errors.push(format!("no channel {}", s.channel));
                } else if subs.values().any(|&id| id == s.id) {
                    errors.push(format!("subscription id {} is in use", s.id));
                } else if let Entry::Vacant(e) = subs.entry(s.channel) {
                    e.insert(s.id);
                } else {
                    errors.push(format!("channel {} is subscribed already", s.channel));
                }
            }
            (!errors.is_empty()).then(|| {
                protocol::status(Level::Error, &format!("subscribe: {}", errors.join("; ")))
            })
        }
        ClientOp::Unsubscribe(ids) => {
            lock(&client.subs).retain(|_, id| !ids.contains(id));
            None
        }
        ClientOp::Refused(why) => {
            shared.counts.refused.fetch_add(1, Ordering::Relaxed);
            Some(protocol::status(Level::Error, &why))
        }
        ClientOp::Invalid(why) => Some(protocol::status(Level::Error, &why)),
    }
}
