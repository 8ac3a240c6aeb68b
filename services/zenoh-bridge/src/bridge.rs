//! The bridge as a process: shared-memory topics out to Zenoh, and the
//! subscribed topics of other vehicles in, read-only.

use std::collections::BTreeMap;
use std::time::Duration;

use uam_msgs::{Hop, Message, NodeId, ServiceState, Topic};
use uam_runtime::{
    CommonArgs, Event, Flow, Input, Ipc, Publisher, Runtime, Subscriber, Timer, mono_ns,
};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber as ZSubscriber;
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use crate::fresh::Verdict;
use crate::session::{self, ZenohError, now_ns, stamp_ns};
use crate::settings::Settings;
use crate::stats::{Drop, Stats};
use crate::types::{TypeVisitor, with_type};
use crate::{key, wire};

/// How often inbound samples are taken from Zenoh into shared memory, Hz
/// (only when `zenoh.subscribe` names something).
pub const INBOUND_HZ: f64 = 200.0;

/// One topic going out: its shared-memory subscriber and Zenoh publisher.
trait Out {
    fn input(&self) -> &dyn Input;
    fn topic(&self) -> &str;
    /// Sends every pending message; returns how many went out.
    fn pump(&self, session: &Session, stats: &mut Stats) -> u64;
}

struct OutOf<T: Message> {
    sub: Subscriber<T>,
    publisher: zenoh::pubsub::Publisher<'static>,
    attachment: Vec<u8>,
}

impl<T: Message> Out for OutOf<T> {
    fn input(&self) -> &dyn Input {
        &self.sub
    }
    fn topic(&self) -> &str {
        self.sub.topic()
    }
    fn pump(&self, session: &Session, stats: &mut Stats) -> u64 {
        let mut n = 0;
        while let Some(r) = self.sub.receive() {
            let put = self
                .publisher
                .put(wire::encode(&r.msg))
                .attachment(self.attachment.clone())
                .timestamp(session.new_timestamp())
                .wait();
            match put {
                Ok(()) => {
                    stats.sent(self.sub.topic());
                    n += 1;
                }
                Err(e) => {
                    stats.dropped(self.sub.topic(), Drop::Failed);
                    stats.last_error = Some(format!("put {}: {e}", self.sub.topic()));
                }
            }
        }
        n
    }
}

struct MakeOut<'a> {
    ipc: &'a Ipc,
    session: &'a Session,
    vehicle: &'a str,
    topic: &'a str,
}

impl TypeVisitor for MakeOut<'_> {
    type Out = Result<Box<dyn Out>, anyhow::Error>;
    fn visit<T: Message>(self, topic: Topic<T>) -> Self::Out {
        let sub = self.ipc.subscriber(&topic)?;
        let ke = key::key_expr(self.vehicle, self.topic);
        let publisher = self
            .session
            .declare_publisher(ke.clone())
            .congestion_control(CongestionControl::Drop)
            .express(true)
            .wait()
            .map_err(|e| ZenohError::session(format!("publisher {ke}"), e))?;
        Ok(Box::new(OutOf {
            sub,
            publisher,
            attachment: wire::attachment_of::<T>(),
        }))
    }
}

/// One topic coming in: the local publisher of `remote/<vehicle>/<topic>`.
trait In {
    /// Republishes a checked sample `age_ns` old at arrival, restamped to
    /// the local clock (`local_now_ns` minus the age).
    fn publish(
        &mut self,
        attachment: Option<&[u8]>,
        payload: &[u8],
        age_ns: u64,
        local_now_ns: u64,
    ) -> Result<(), (Drop, String)>;
}

struct InOf<T: Message> {
    publisher: Publisher<T>,
}

impl<T: Message> In for InOf<T> {
    fn publish(
        &mut self,
        attachment: Option<&[u8]>,
        payload: &[u8],
        age_ns: u64,
        local_now_ns: u64,
    ) -> Result<(), (Drop, String)> {
        let mut msg: T =
            wire::decode(attachment, payload).map_err(|e| (Drop::Layout, e.to_string()))?;
        // The stamp is the other machine's clock: turn it into ours, so that
        // a reader's staleness check works.
        msg.header_mut().stamp_ns = local_now_ns.saturating_sub(age_ns);
        let mono = mono_ns();
        msg.header_mut().trace.push(Hop {
            node_id: NodeId::ZenohBridge as u64,
            recv_ns: mono,
            send_ns: mono,
        });
        self.publisher
            .publish(msg)
            .map(|_| ())
            .map_err(|e| (Drop::Failed, e.to_string()))
    }
}

struct MakeIn<'a> {
    ipc: &'a Ipc,
    topic: String,
}

impl TypeVisitor for MakeIn<'_> {
    type Out = Result<Box<dyn In>, uam_runtime::RuntimeError>;
    fn visit<T: Message>(self, _: Topic<T>) -> Self::Out {
        Ok(Box::new(InOf {
            publisher: self.ipc.publisher(&Topic::<T>::owned(self.topic))?,
        }))
    }
}

/// The inbound side: the Zenoh subscribers of `zenoh.subscribe` and the
/// local publishers made as other vehicles' topics appear.
struct Inbound {
    subs: Vec<ZSubscriber<FifoChannelHandler<Sample>>>,
    sinks: BTreeMap<String, Box<dyn In>>,
}

impl Inbound {
    fn new(session: &Session, settings: &Settings) -> Result<Self, ZenohError> {
        let mut subs = Vec::new();
        for s in &settings.zenoh.subscribe {
            let ke = key::subscribe_expr(s);
            let ke = if ke.ends_with("/*") {
                format!("{ke}*")
            } else {
                ke
            };
            subs.push(
                session
                    .declare_subscriber(ke.clone())
                    .with(zenoh::handlers::FifoChannel::new(1024))
                    .wait()
                    .map_err(|e| ZenohError::session(format!("subscribe {ke}"), e))?,
            );
        }
        Ok(Inbound {
            subs,
            sinks: BTreeMap::new(),
        })
    }

    /// Takes every pending sample; returns how many were delivered.
    fn pump(
        &mut self,
        ipc: &Ipc,
        session: &Session,
        settings: &Settings,
        local_now_ns: u64,
        stats: &mut Stats,
    ) -> u64 {
        let mut n = 0;
        for sub in &self.subs {
            while let Ok(Some(sample)) = sub.try_recv() {
                let ke = sample.key_expr().as_str();
                let Some((vehicle, topic)) = key::parse_key(ke) else {
                    stats.dropped(ke, Drop::Refused);
                    continue;
                };
                let name = format!("{vehicle}/{topic}");
                if !settings.admits(vehicle, topic) {
                    stats.dropped(&name, Drop::Refused);
                    continue;
                }
                let verdict = settings
                    .freshness
                    .decide(sample.timestamp().map(stamp_ns), now_ns(session));
                if let Some(why) = Drop::of(verdict) {
                    stats.dropped(&name, why);
                    continue;
                }
                let age = match verdict {
                    Verdict::Fresh(a) => a,
                    _ => 0,
                };
                let local = key::remote_topic(vehicle, topic);
                if !self.sinks.contains_key(&local) {
                    match with_type(
                        topic,
                        MakeIn {
                            ipc,
                            topic: local.clone(),
                        },
                    ) {
                        Some(Ok(sink)) => {
                            self.sinks.insert(local.clone(), sink);
                        }
                        Some(Err(e)) => {
                            stats.dropped(&name, Drop::Failed);
                            stats.last_error = Some(format!("{local}: {}", e.report()));
                            continue;
                        }
                        None => {
                            stats.dropped(&name, Drop::Layout);
                            stats.last_error = Some(format!("{name}: no topic of this stack"));
                            continue;
                        }
                    }
                }
                let attachment = sample.attachment().map(|a| a.to_bytes().into_owned());
                let payload = sample.payload().to_bytes();
                let sink = self.sinks.get_mut(&local).expect("inserted above");
                match sink.publish(attachment.as_deref(), &payload, age, local_now_ns) {
                    Ok(()) => {
                        stats.delivered(&name, age);
                        n += 1;
                    }
                    Err((why, e)) => {
                        if why == Drop::Layout {
                            tracing::warn!("refused {name}: {e}");
                        }
                        stats.dropped(&name, why);
                        stats.last_error = Some(format!("{name}: {e}"));
                    }
                }
            }
        }
        n
    }
}

/// Runs the bridge of the stack with IPC prefix `common.ipc_prefix` until
/// SIGTERM or SIGINT.
pub fn run(common: &CommonArgs) -> anyhow::Result<()> {
    let airframe = common.load_airframe()?;
    let settings = Settings::new(&airframe.zenoh)?;
    let mut rt = Runtime::new("zenoh-bridge", NodeId::ZenohBridge, common, &airframe)?;
    let session = session::open(&airframe.zenoh)?;
    let mut outs: Vec<Box<dyn Out>> = Vec::new();
    for t in &settings.publish {
        let made = with_type(
            t,
            MakeOut {
                ipc: rt.ipc(),
                session: &session,
                vehicle: &settings.vehicle,
                topic: t,
            },
        );
        match made {
            Some(out) => outs.push(out?),
            None => anyhow::bail!("zenoh.publish: `{t}` is no topic of the stack"),
        }
    }
    let mut inbound = Inbound::new(&session, &settings)?;
    tracing::info!(
        "zenoh session {} as vehicle {}: {} topics out ({}), {} subscriptions in",
        session.zid(),
        settings.vehicle,
        outs.len(),
        outs.iter()
            .map(|o| o.topic())
            .collect::<Vec<_>>()
            .join(", "),
        settings.zenoh.subscribe.len()
    );
    let inputs: Vec<&dyn Input> = outs.iter().map(|o| o.input()).collect();
    let mut timers = vec![Timer::hz(airframe.rates.health_hz)];
    if !settings.zenoh.subscribe.is_empty() {
        timers.push(Timer::hz(INBOUND_HZ));
    }
    let mut stats = Stats::default();
    // The loop borrows the runtime: inbound topics are opened on a node of
    // their own.
    let ipc_for_in = match settings.zenoh.subscribe.is_empty() {
        true => None,
        false => Some(Ipc::new(
            &uam_runtime::node_name(&common.ipc_prefix, "zenoh-bridge-in"),
            &common.ipc_prefix,
        )?),
    };
    rt.ctx().health.detail = "starting".into();
    rt.run(&inputs, &mut timers, |ctx, ev| {
        match ev {
            Event::Input(i) => {
                ctx.health.messages_in += outs[i].pump(&session, &mut stats);
            }
            Event::Timer(0) => {
                stats.linked = session::links(&session);
                let c = stats.counters();
                ctx.health.state = Some(ServiceState::Ok);
                ctx.health.counters = c.to_slots();
                ctx.health.messages_out = c.sent;
                ctx.health.detail = stats.detail();
            }
            Event::Timer(_) => {
                if let (Some(ipc), Some(now)) = (&ipc_for_in, ctx.now_ns()) {
                    ctx.health.messages_in +=
                        inbound.pump(ipc, &session, &settings, now, &mut stats);
                }
            }
        }
        Flow::Continue
    })?;
    let _ = session.close().wait();
    Ok(())
}

/// How long a process test or tool waits for the first link, by default.
pub const LINK_TIMEOUT: Duration = Duration::from_secs(10);
