//! `uam view`: a live Foxglove view of a running UAM flight stack, over
//! Foxglove's WebSocket protocol (subprotocol `foxglove.websocket.v1`).
//!
//! The server subscribes to the stack's topics over iceoryx2 (every topic,
//! or those `--topics` selects) and serves each as a JSON channel with its
//! JSON Schema, the same channels as a recording's. From `state`,
//! `health/<service>` and `trace/hops` it also builds Foxglove's
//! well-known-schema channels `/tf`, `/ee`, `/target`, `/joints`,
//! `/scene`, `/limits`, `/log` and `/latency` ([`uam_foxglove`], through
//! the recorder's [`uam_recorder::view::View`]). Every message is stamped
//! with the UTC time it was received (the monotonic clock mapped to UTC
//! once at start), so that Foxglove shows the wall time.
//!
//! It is read-only: it creates no publisher on the stack and declares no
//! capability to its clients; a client's advertise, message data, service
//! call or parameter request is answered with an error status and
//! otherwise ignored. It listens on `127.0.0.1:8765` by default.
//!
//! Memory is bounded: each client has a queue of [`server::QUEUE`] frames
//! and a socket write buffer of at most [`server::MAX_WRITE_BUFFER`]
//! bytes; a slow client loses messages (counted), and the IPC loop never
//! waits for a client.
//!
//! # Connecting Foxglove
//!
//! 1. Run the stack, then `uam view` (with the stack's `--ipc-prefix` if
//!    it has one).
//! 2. In Foxglove: *Open connection* → *Foxglove WebSocket* →
//!    `ws://127.0.0.1:8765`.
//! 3. For the 3D panel, the plots of EE error, joints and hop latencies,
//!    import the layout `libs/foxglove/uam.foxglove-layout.json` (*Layouts*
//!    → *Import from file*); it reads the same channels as a recording.
//!
//! To view a vehicle from a laptop, forward the port over SSH
//! (`ssh -L 8765:127.0.0.1:8765 vehicle`) rather than listening on
//! another address: the view has no authentication.

pub mod protocol;
pub mod server;

use std::any::Any;
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use serde::Serialize;
use uam_config::Airframe;
use uam_msgs::{Message, Topic, topics};
use uam_recorder::ClockMap;
use uam_recorder::view::{View, ViewMsg};
use uam_runtime::{Ipc, Subscriber};

pub use server::Server;

/// The address `uam view` listens on by default.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8765";

/// What can go wrong in the view.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The listening socket could not be opened.
    #[error("listen on {addr}: {source}")]
    Listen {
        /// The address.
        addr: SocketAddr,
        /// The error.
        source: std::io::Error,
    },
    /// A `--topics` pattern selects nothing.
    #[error("--topics: `{0}` is no topic of the stack (see `uam top`)")]
    UnknownTopic(String),
    /// Selecting the topics failed otherwise.
    #[error(transparent)]
    Topics(uam_recorder::RecorderError),
    /// The IPC side failed.
    #[error(transparent)]
    Runtime(#[from] uam_runtime::RuntimeError),
    /// The wait loop failed.
    #[error("wait set: {0}")]
    Wait(String),
}

/// What to serve.
#[derive(Debug, Clone)]
pub struct Options {
    /// IPC prefix of the stack.
    pub ipc_prefix: String,
    /// Address to listen on (port 0: any free port).
    pub listen: SocketAddr,
    /// Topic patterns (`state`, `plan/*`, `health/*`); empty: every topic.
    pub topics: Vec<String>,
    /// The stack's airframe (the arm's geometry for `/tf` and `/scene`).
    pub airframe: Airframe,
}

/// Counts of a view that ended.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Messages taken from the stack.
    pub received: u64,
    /// Messages written to clients.
    pub sent: u64,
    /// Messages dropped for slow clients.
    pub dropped: u64,
    /// Client requests refused (publishing, services, parameters).
    pub refused: u64,
    /// Clients that connected.
    pub clients: u64,
}

/// The channels of a view of `names` (from [`uam_recorder::taps::select`]):
/// the stack's topics with ids from 1 in that order, then the Foxglove
/// channels of [`uam_foxglove::channels`].
pub fn channels(names: &[String]) -> Vec<protocol::Channel> {
    let mut out = Vec::new();
    macro_rules! fixed {
        ($($(#[$doc:meta])* $field:ident, $c:ident, $t:ty, $name:literal, $kind:ident;)*) => {
            for n in names {
                let spec = match n.as_str() {
                    $( $name => uam_recorder::taps::channel_of::<$t>($name), )*
                    h if h.starts_with("health/") => {
                        uam_recorder::taps::channel_of::<uam_msgs::Health>(h)
                    }
                    _ => continue,
                };
                let id = out.len() as u32 + 1;
                out.push(protocol::Channel::json(id, &spec.topic, &spec.schema_name, &spec.schema));
            }
        };
    }
    uam_msgs::for_each_topic!(fixed);
    for c in uam_foxglove::channels() {
        let id = out.len() as u32 + 1;
        out.push(protocol::Channel::json(
            id,
            c.topic,
            c.schema_name,
            c.schema.as_bytes(),
        ));
    }
    out
}

/// Where drained messages go: the server, and the Foxglove view built
/// from copies of them.
struct Out<'a> {
    server: &'a Server,
    view: &'a mut View,
    clock: ClockMap,
    /// Foxglove topic → channel id.
    fox: &'a HashMap<String, u32>,
    received: u64,
}

impl Out<'_> {
    fn take<T: Message + Serialize + 'static>(&mut self, channel: u32, msg: &T, recv_ns: u64) {
        self.received += 1;
        if self.server.has_subscribers(channel)
            && let Ok(json) = serde_json::to_vec(msg)
        {
            self.server.send(channel, self.clock.utc(recv_ns), &json);
        }
        if let Some(v) = ViewMsg::of(msg as &dyn Any, recv_ns) {
            let (server, fox) = (self.server, self.fox);
            self.view.convert(&v, &mut |item| {
                if let Some(&id) = fox.get(&item.channel.topic)
                    && server.has_subscribers(id)
                {
                    server.send(id, item.stamp_ns, &item.json);
                }
            });
        }
    }
}

/// A subscriber on one stack topic and its channel id.
trait Source {
    /// The wake-up listener (`None`: a topic sampled on the loop's tick,
    /// such as `sim/clock`, which is published without wake-ups).
    fn listener(&self) -> Option<&Listener<ipc::Service>>;
    /// Takes every message that arrived.
    fn drain(&self, out: &mut Out<'_>);
}

struct SourceOf<T: Message> {
    sub: Subscriber<T>,
    channel: u32,
    sampled: bool,
    last_seq: std::cell::Cell<Option<u64>>,
}

impl<T: Message + Serialize + 'static> Source for SourceOf<T> {
    fn listener(&self) -> Option<&Listener<ipc::Service>> {
        (!self.sampled).then(|| self.sub.listener())
    }
    fn drain(&self, out: &mut Out<'_>) {
        if self.sampled {
            if let Some(r) = self.sub.latest() {
                let seq = r.msg.header().seq;
                if self.last_seq.replace(Some(seq)) != Some(seq) {
                    out.take(self.channel, &r.msg, r.recv_ns);
                }
            }
            return;
        }
        self.sub.clear_wakeups();
        while let Some(r) = self.sub.receive() {
            out.take(self.channel, &r.msg, r.recv_ns);
        }
    }
}

fn source<T: Message + Serialize + 'static>(
    ipc: &Ipc,
    t: &Topic<T>,
    channel: u32,
) -> Result<Box<dyn Source>, ViewError> {
    Ok(Box::new(SourceOf {
        sub: ipc.subscriber(t)?,
        channel,
        sampled: t.name() == topics::SIM_CLOCK.name(),
        last_seq: std::cell::Cell::new(None),
    }))
}

/// A subscriber for each stack channel of `channels`.
fn sources(ipc: &Ipc, channels: &[protocol::Channel]) -> Result<Vec<Box<dyn Source>>, ViewError> {
    let mut v = Vec::new();
    macro_rules! fixed {
        ($($(#[$doc:meta])* $field:ident, $c:ident, $t:ty, $name:literal, $kind:ident;)*) => {
            for c in channels {
                match c.topic.as_str() {
                    $( $name => v.push(source(ipc, &topics::$c, c.id)?), )*
                    h if h.starts_with("health/") => {
                        v.push(source(ipc, &topics::health(&h["health/".len()..]), c.id)?)
                    }
                    _ => {}
                }
            }
        };
    }
    uam_msgs::for_each_topic!(fixed);
    Ok(v)
}

/// Serves the stack until `stop` is set, or SIGINT or SIGTERM; calls
/// `ready` with the address it listens on once the stack's topics are
/// subscribed and clients can connect.
pub fn run(
    opts: &Options,
    stop: &AtomicBool,
    ready: impl FnOnce(SocketAddr),
) -> Result<Stats, ViewError> {
    let names = uam_recorder::taps::select(&opts.topics).map_err(|e| match e {
        uam_recorder::RecorderError::UnknownTopic(t) => ViewError::UnknownTopic(t),
        other => ViewError::Topics(other),
    })?;
    let channels = channels(&names);
    let fox: HashMap<String, u32> = channels
        .iter()
        .filter(|c| c.schema_name.starts_with("foxglove."))
        .map(|c| (c.topic.clone(), c.id))
        .collect();
    // A tool's node name, never a service's: the view is no part of the
    // stack and publishes nothing on it.
    let ipc = Ipc::new(
        &format!("tool:uam-view-{}", std::process::id()),
        &opts.ipc_prefix,
    )?;
    let sources = sources(&ipc, &channels)?;
    let clock = ClockMap::now();
    let mut view = View::new(&opts.airframe, clock, None);
    let server =
        Server::bind(opts.listen, "uam view", &opts.ipc_prefix, channels).map_err(|source| {
            ViewError::Listen {
                addr: opts.listen,
                source,
            }
        })?;

    let ws = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| ViewError::Wait(format!("{e:?}")))?;
    let mut guards = Vec::new();
    for s in &sources {
        if let Some(l) = s.listener() {
            guards.push(
                ws.attach_notification(l)
                    .map_err(|e| ViewError::Wait(format!("{e:?}")))?,
            );
        }
    }
    // Bounds every sleep: `stop` is looked at, and sampled topics taken,
    // at least this often.
    let _tick = ws
        .attach_interval(Duration::from_millis(50))
        .map_err(|e| ViewError::Wait(format!("{e:?}")))?;
    tracing::info!(
        "uam view: {} channels on ws://{}",
        server.channels().len(),
        server.local_addr()
    );
    ready(server.local_addr());
    let mut out = Out {
        server: &server,
        view: &mut view,
        clock,
        fox: &fox,
        received: 0,
    };
    while !stop.load(Ordering::Relaxed) {
        match ws.wait_and_process_once(|_| CallbackProgression::Continue) {
            Ok(WaitSetRunResult::TerminationRequest) => break,
            Ok(_) => {}
            Err(e) => return Err(ViewError::Wait(format!("{e:?}"))),
        }
        // Draining a topic without news is one empty receive: cheaper than
        // sorting out which listener fired.
        for s in &sources {
            s.drain(&mut out);
        }
    }
    let received = out.received;
    Ok(Stats {
        received,
        sent: server.sent(),
        dropped: server.dropped(),
        refused: server.refused(),
        clients: server.clients(),
    })
}
