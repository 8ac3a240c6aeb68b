//! The transports of the latency benchmark: a sending side (in the `uam
//! bench` process) and a receiving side (a `uam bench peer` child process),
//! for `uam-runtime`, raw iceoryx2 (typed message and byte slice), UDP
//! loopback, Unix datagram and Unix stream sockets.
//!
//! Every message carries its index and the sender's `CLOCK_MONOTONIC` send
//! time; the receiver takes the time right after it has the whole message,
//! so one hop is `recv − send` on the one system clock. Receivers block:
//! on an iceoryx2 WaitSet woken by the topic's event (the runtime's own wait
//! loop for `runtime`), or in a blocking `recv`/`read` for the sockets.
//! Datagram payloads above [`CHUNK`] go as several datagrams (UDP cannot
//! carry more than 64 KiB in one); each chunk repeats the 24-byte header.

use anyhow::{Context, Result, anyhow, bail};
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::io::{Read, Write};
use std::net::UdpSocket;
use std::os::unix::net::{UnixDatagram, UnixListener, UnixStream};
use std::time::Duration;
use uam_msgs::{NodeId, UamState, topics};
use uam_runtime::{CommonArgs, Flow, Ipc, Runtime, mono_ns};

/// Index of the message that tells a receiver to stop.
pub const STOP: u64 = u64::MAX;
/// Largest datagram the socket transports send.
pub const CHUNK: usize = 65_000;
const HEADER: usize = 24;

/// A transport under test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Kind {
    /// `uam-runtime` `Publisher::publish` of a `UamState`, received in `Runtime::spin`.
    Runtime,
    /// Raw iceoryx2 publish-subscribe of a `UamState` plus an event notify, WaitSet receiver.
    IoxMsg,
    /// Raw iceoryx2 publish-subscribe of a `[u8]` slice plus an event notify, WaitSet receiver.
    IoxSlice,
    /// UDP over loopback, blocking `recv`.
    Udp,
    /// Unix datagram socket, blocking `recv`.
    UdsDgram,
    /// Unix stream socket, blocking `read_exact`.
    UdsStream,
}

impl Kind {
    /// Short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Runtime => "uam-runtime",
            Kind::IoxMsg => "iceoryx2",
            Kind::IoxSlice => "iceoryx2-slice",
            Kind::Udp => "udp",
            Kind::UdsDgram => "uds-dgram",
            Kind::UdsStream => "uds-stream",
        }
    }
}

fn service(name: &str) -> Result<ServiceName> {
    name.try_into()
        .map_err(|e| anyhow!("bad service name {name}: {e:?}"))
}

fn iox_node(what: &str) -> Result<Node<ipc::Service>> {
    uam_runtime::quiet_iceoryx2();
    uam_runtime::sweep_torn_shm();
    let n = format!("bench-{what}-{}", std::process::id());
    let name: NodeName = n.as_str().try_into().map_err(|e| anyhow!("{e:?}"))?;
    NodeBuilder::new()
        .name(&name)
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("create node: {e:?}"))
}

type Msg = UamState;

fn event_factory(
    node: &Node<ipc::Service>,
    name: &ServiceName,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>> {
    node.service_builder(name)
        .event()
        .max_listeners(16)
        .max_notifiers(2)
        .open_or_create()
        .map_err(|e| anyhow!("event service: {e:?}"))
}

/// Sends one datagram on a connected socket.
pub type SendFn = Box<dyn Fn(&[u8]) -> std::io::Result<usize>>;

/// The sending side of one transport.
pub enum Sender {
    /// Through `uam-runtime`.
    Runtime(Box<(Ipc, uam_runtime::Publisher<Msg>)>),
    /// Raw iceoryx2 typed.
    IoxMsg(Box<IoxMsgSender>),
    /// Raw iceoryx2 slice.
    IoxSlice(Box<IoxSliceSender>),
    /// A connected datagram socket (UDP or Unix).
    Dgram(SendFn),
    /// A connected Unix stream.
    Stream(UnixStream),
}

/// Raw iceoryx2 typed sender.
pub struct IoxMsgSender {
    _node: Node<ipc::Service>,
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, Msg, ()>,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
}

/// Raw iceoryx2 slice sender.
pub struct IoxSliceSender {
    _node: Node<ipc::Service>,
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, [u8], ()>,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
}

fn slice_factory(
    node: &Node<ipc::Service>,
    name: &ServiceName,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>>
{
    node.service_builder(name)
        .publish_subscribe::<[u8]>()
        .max_publishers(1)
        .max_subscribers(16)
        .subscriber_max_buffer_size(16)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| anyhow!("slice service: {e:?}"))
}

fn msg_factory(
    node: &Node<ipc::Service>,
    name: &ServiceName,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Msg, ()>>
{
    node.service_builder(name)
        .publish_subscribe::<Msg>()
        .max_publishers(1)
        .max_subscribers(16)
        .subscriber_max_buffer_size(16)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| anyhow!("message service: {e:?}"))
}

fn header(buf: &mut [u8], idx: u64, send_ns: u64, chunk: u32, chunks: u32) {
    buf[0..8].copy_from_slice(&idx.to_le_bytes());
    buf[8..16].copy_from_slice(&send_ns.to_le_bytes());
    buf[16..20].copy_from_slice(&chunk.to_le_bytes());
    buf[20..24].copy_from_slice(&chunks.to_le_bytes());
}

fn read_u64(b: &[u8], at: usize) -> u64 {
    let mut x = [0u8; 8];
    x.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(x)
}

fn read_u32(b: &[u8], at: usize) -> u32 {
    let mut x = [0u8; 4];
    x.copy_from_slice(&b[at..at + 4]);
    u32::from_le_bytes(x)
}

fn big_buffers(fd: &impl std::os::fd::AsFd) {
    use nix::sys::socket::{setsockopt, sockopt};
    let _ = setsockopt(fd, sockopt::RcvBuf, &(4 << 20));
    let _ = setsockopt(fd, sockopt::SndBuf, &(4 << 20));
}

impl Sender {
    /// Connects to a receiver that reported `addr` (iceoryx2 service name,
    /// UDP port or socket path).
    pub fn connect(kind: Kind, addr: &str, size: usize) -> Result<Self> {
        Ok(match kind {
            Kind::Runtime => {
                let ipc = Ipc::new(&format!("bench-src-{}", std::process::id()), addr)?;
                let p = ipc.publisher(&topics::STATE)?;
                Sender::Runtime(Box::new((ipc, p)))
            }
            Kind::IoxMsg => {
                let node = iox_node("src")?;
                let name = service(addr)?;
                let publisher = msg_factory(&node, &name)?
                    .publisher_builder()
                    .create()
                    .map_err(|e| anyhow!("publisher: {e:?}"))?;
                let notifier = event_factory(&node, &name)?
                    .notifier_builder()
                    .create()
                    .map_err(|e| anyhow!("notifier: {e:?}"))?;
                Sender::IoxMsg(Box::new(IoxMsgSender {
                    _node: node,
                    publisher,
                    notifier,
                }))
            }
            Kind::IoxSlice => {
                let node = iox_node("src")?;
                let name = service(addr)?;
                let publisher = slice_factory(&node, &name)?
                    .publisher_builder()
                    .initial_max_slice_len(size)
                    .create()
                    .map_err(|e| anyhow!("publisher: {e:?}"))?;
                let notifier = event_factory(&node, &name)?
                    .notifier_builder()
                    .create()
                    .map_err(|e| anyhow!("notifier: {e:?}"))?;
                Sender::IoxSlice(Box::new(IoxSliceSender {
                    _node: node,
                    publisher,
                    notifier,
                }))
            }
            Kind::Udp => {
                let s = UdpSocket::bind("127.0.0.1:0")?;
                big_buffers(&s);
                s.connect(addr)
                    .with_context(|| format!("connect udp {addr}"))?;
                Sender::Dgram(Box::new(move |b| s.send(b)))
            }
            Kind::UdsDgram => {
                let s = UnixDatagram::unbound()?;
                big_buffers(&s);
                s.connect(addr).with_context(|| format!("connect {addr}"))?;
                Sender::Dgram(Box::new(move |b| s.send(b)))
            }
            Kind::UdsStream => {
                let s = UnixStream::connect(addr).with_context(|| format!("connect {addr}"))?;
                big_buffers(&s);
                Sender::Stream(s)
            }
        })
    }

    /// Sends message `idx` of `buf.len()` bytes, stamped with the send time.
    pub fn send(&mut self, idx: u64, buf: &mut [u8]) -> Result<()> {
        match self {
            Sender::Runtime(b) => {
                let mut m = Msg::default();
                m.header.trace.trace_id = idx;
                m.header.trace.origin_ns = mono_ns();
                b.1.publish(m)?;
            }
            Sender::IoxMsg(s) => {
                let mut m = Msg::default();
                m.header.trace.trace_id = idx;
                m.header.trace.origin_ns = mono_ns();
                let sample = s.publisher.loan_uninit().map_err(|e| anyhow!("{e:?}"))?;
                sample
                    .write_payload(m)
                    .send()
                    .map_err(|e| anyhow!("{e:?}"))?;
                s.notifier.notify().map_err(|e| anyhow!("{e:?}"))?;
            }
            Sender::IoxSlice(s) => {
                header(buf, idx, mono_ns(), 0, 1);
                let sample = s
                    .publisher
                    .loan_slice_uninit(buf.len())
                    .map_err(|e| anyhow!("{e:?}"))?;
                sample
                    .write_from_slice(buf)
                    .send()
                    .map_err(|e| anyhow!("{e:?}"))?;
                s.notifier.notify().map_err(|e| anyhow!("{e:?}"))?;
            }
            Sender::Dgram(send) => {
                let chunks = buf.len().div_ceil(CHUNK).max(1);
                let t = mono_ns();
                for c in 0..chunks {
                    let lo = c * CHUNK;
                    let hi = (lo + CHUNK).min(buf.len());
                    let part = &mut buf[lo..hi];
                    if part.len() < HEADER {
                        bail!("payload chunk below {HEADER} bytes");
                    }
                    header(part, idx, t, c as u32, chunks as u32);
                    send(part)?;
                }
            }
            Sender::Stream(s) => {
                header(buf, idx, mono_ns(), 0, 1);
                s.write_all(buf)?;
            }
        }
        Ok(())
    }
}

/// Receives until the stop message or `idle` without traffic; returns
/// `(index, one-way latency ns)` per message. `ready` is called with the
/// address to give the sender once the receiver listens.
pub fn receive(
    kind: Kind,
    addr: &str,
    size: usize,
    idle: Duration,
    ready: &mut dyn FnMut(&str),
) -> Result<Vec<(u64, u64)>> {
    let mut out = Vec::new();
    match kind {
        Kind::Runtime => {
            let args = CommonArgs {
                ipc_prefix: addr.to_string(),
                ..Default::default()
            };
            let airframe = uam_config::Airframe::paper();
            let name = format!("bench-peer-{}", std::process::id());
            let mut rt = Runtime::new(&name, NodeId::Tool, &args, &airframe)?;
            let sub = rt.ipc().subscriber(&topics::STATE)?;
            ready(addr);
            let mut last = mono_ns();
            let state_in = rt.attach(&sub);
            let idle_check = rt.timer(uam_runtime::Timer::every(idle));
            rt.spin(|_, ev| {
                if ev.is(state_in) {
                    while let Some(r) = sub.receive() {
                        let t = &r.msg.header.trace;
                        if t.trace_id == STOP {
                            return Flow::Stop;
                        }
                        out.push((t.trace_id, r.recv_ns.saturating_sub(t.origin_ns)));
                        last = r.recv_ns;
                    }
                } else if ev.is(idle_check)
                    && mono_ns().saturating_sub(last) > idle.as_nanos() as u64
                {
                    return Flow::Stop;
                }
                Flow::Continue
            })?;
        }
        Kind::IoxMsg | Kind::IoxSlice => {
            let node = iox_node("peer")?;
            let name = service(addr)?;
            let listener = event_factory(&node, &name)?
                .listener_builder()
                .create()
                .map_err(|e| anyhow!("listener: {e:?}"))?;
            if kind == Kind::IoxMsg {
                let sub = msg_factory(&node, &name)?
                    .subscriber_builder()
                    .create()
                    .map_err(|e| anyhow!("subscriber: {e:?}"))?;
                ready(addr);
                wait_loop(&listener, idle, &mut || {
                    while let Ok(Some(s)) = sub.receive() {
                        let now = mono_ns();
                        let t = &s.payload().header.trace;
                        if t.trace_id == STOP {
                            return false;
                        }
                        out.push((t.trace_id, now.saturating_sub(t.origin_ns)));
                    }
                    true
                })?;
            } else {
                let sub = slice_factory(&node, &name)?
                    .subscriber_builder()
                    .create()
                    .map_err(|e| anyhow!("subscriber: {e:?}"))?;
                ready(addr);
                wait_loop(&listener, idle, &mut || {
                    while let Ok(Some(s)) = sub.receive() {
                        let now = mono_ns();
                        let b = s.payload();
                        if b.len() < HEADER {
                            continue;
                        }
                        let idx = read_u64(b, 0);
                        if idx == STOP {
                            return false;
                        }
                        out.push((idx, now.saturating_sub(read_u64(b, 8))));
                    }
                    true
                })?;
            }
        }
        Kind::Udp => {
            let s = UdpSocket::bind("127.0.0.1:0")?;
            big_buffers(&s);
            s.set_read_timeout(Some(idle))?;
            let port = s.local_addr()?.to_string();
            ready(&port);
            dgram_loop(|b| s.recv(b), &mut out);
        }
        Kind::UdsDgram => {
            let _ = std::fs::remove_file(addr);
            let s = UnixDatagram::bind(addr).with_context(|| format!("bind {addr}"))?;
            big_buffers(&s);
            s.set_read_timeout(Some(idle))?;
            ready(addr);
            dgram_loop(|b| s.recv(b), &mut out);
            let _ = std::fs::remove_file(addr);
        }
        Kind::UdsStream => {
            let _ = std::fs::remove_file(addr);
            let l = UnixListener::bind(addr).with_context(|| format!("bind {addr}"))?;
            ready(addr);
            let (mut s, _) = l.accept()?;
            big_buffers(&s);
            s.set_read_timeout(Some(idle))?;
            let mut buf = vec![0u8; size.max(HEADER)];
            while s.read_exact(&mut buf).is_ok() {
                let now = mono_ns();
                let idx = read_u64(&buf, 0);
                if idx == STOP {
                    break;
                }
                out.push((idx, now.saturating_sub(read_u64(&buf, 8))));
            }
            let _ = std::fs::remove_file(addr);
        }
    }
    Ok(out)
}

/// Sleeps on a WaitSet woken by `listener`; calls `f` per wake-up until it
/// returns false, a signal arrives or `idle` passes without a wake-up.
fn wait_loop(
    listener: &Listener<ipc::Service>,
    idle: Duration,
    f: &mut dyn FnMut() -> bool,
) -> Result<()> {
    let ws = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("waitset: {e:?}"))?;
    let guard = ws
        .attach_notification(listener)
        .map_err(|e| anyhow!("attach: {e:?}"))?;
    loop {
        let mut woke = false;
        let r = ws.wait_and_process_once_with_timeout(
            |id| {
                if id.has_event_from(&guard) {
                    woke = true;
                }
                CallbackProgression::Continue
            },
            idle,
        );
        match r {
            // EINTR from any signal: wait again (SIGINT/SIGTERM come back as a termination request).
            Ok(WaitSetRunResult::Interrupt) => continue,
            Ok(WaitSetRunResult::AllEventsHandled) | Ok(WaitSetRunResult::StopRequest) => {}
            Ok(WaitSetRunResult::TerminationRequest) => return Ok(()),
            Err(e) => return Err(anyhow!("wait: {e:?}")),
        }
        if !woke {
            return Ok(());
        }
        let _ = listener.try_wait(|_| {});
        if !f() {
            return Ok(());
        }
    }
}

/// Reassembles chunked datagrams; a message counts when its last chunk
/// arrives after all the others.
fn dgram_loop(
    mut recv: impl FnMut(&mut [u8]) -> std::io::Result<usize>,
    out: &mut Vec<(u64, u64)>,
) {
    let mut buf = vec![0u8; 65_536];
    let (mut cur, mut got) = (STOP, 0u32);
    while let Ok(n) = recv(&mut buf) {
        let now = mono_ns();
        if n < HEADER {
            continue;
        }
        let (idx, sent) = (read_u64(&buf, 0), read_u64(&buf, 8));
        let (chunk, chunks) = (read_u32(&buf, 16), read_u32(&buf, 20));
        if idx == STOP {
            break;
        }
        if idx != cur {
            cur = idx;
            got = 0;
        }
        if chunk == got {
            got += 1;
        }
        if got == chunks {
            out.push((idx, now.saturating_sub(sent)));
        }
    }
}
