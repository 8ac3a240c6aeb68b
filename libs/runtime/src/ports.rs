//! Typed publisher and subscriber ports over iceoryx2 publish-subscribe,
//! each paired with an event service for wake-ups.

use crate::RuntimeError;
use crate::clock::mono_ns;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::hash::{DefaultHasher, Hash, Hasher};
use uam_msgs::{Message, Topic};

/// Subscribers a topic admits (recorder, `uam top`, `uam echo` and the services).
pub const MAX_SUBSCRIBERS: usize = 16;
/// Publishers a topic admits (a restarted publisher takes a dead one's slot
/// once the dead node is cleaned up).
pub const MAX_PUBLISHERS: usize = 4;
/// Samples a subscriber buffers; older ones are overwritten (safe overflow).
pub const BUFFER: usize = 16;
/// Nodes a service admits.
pub const MAX_NODES: usize = 32;

/// Publishers (and notifiers) `topic` admits: 1 on an actuator topic
/// ([`Topic::single_publisher`]), else [`MAX_PUBLISHERS`]. iceoryx2 fixes
/// the limit when the first port creates the service and refuses an open
/// that asks for more, so every process opens a topic with this value.
pub fn max_publishers<T: Message>(topic: &Topic<T>) -> usize {
    if topic.single_publisher() {
        1
    } else {
        MAX_PUBLISHERS
    }
}

/// Refuses an actuator topic (`wanted == 1`) whose service, as opened,
/// admits `found` publishers other than one: with [`RuntimeError::ActuatorTopicOpen`]
/// naming `service` and `found`. Other topics pass.
pub fn check_publishers(service: &str, wanted: usize, found: usize) -> Result<(), RuntimeError> {
    if wanted == 1 && found != 1 {
        return Err(RuntimeError::ActuatorTopicOpen {
            service: service.to_string(),
            max_publishers: found,
        });
    }
    Ok(())
}

/// One stack instance's view of iceoryx2: a node and the IPC prefix that
/// keeps parallel stacks apart.
pub struct Ipc {
    node: Node<ipc::Service>,
    prefix: String,
}

impl Ipc {
    /// Creates a node named `name` for the stack with IPC prefix `prefix`
    /// (empty: the default stack).
    pub fn new(name: &str, prefix: &str) -> Result<Self, RuntimeError> {
        crate::quiet_iceoryx2();
        crate::sweep_torn_shm();
        let node_name: NodeName = name
            .try_into()
            .map_err(|_| RuntimeError::Name(name.into()))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .create::<ipc::Service>()
            .map_err(|e| RuntimeError::ipc(format!("create node {name}"), e))?;
        Ok(Ipc {
            node,
            prefix: prefix.to_string(),
        })
    }

    /// Fails with [`RuntimeError::AlreadyRunning`] when another live node
    /// has this node's name: the same service of the same stack runs
    /// already. Nodes of processes that died (SIGKILL, a crash) do not
    /// count; iceoryx2 removes them when a node is created.
    pub fn ensure_sole(&self, service: &str) -> Result<(), RuntimeError> {
        let own = *self.node.id();
        let name = self.node.name().as_str().to_string();
        let mut other: Option<i64> = None;
        Node::<ipc::Service>::list(self.node.config(), |state| {
            if let NodeState::Alive(view) = state
                && *view.id() != own
                && let Some(d) = view.details()
                && d.name().as_str() == name
            {
                other = Some(i64::from(d.process_id().value()));
                return CallbackProgression::Stop;
            }
            CallbackProgression::Continue
        })
        .map_err(|e| RuntimeError::ipc("list nodes", e))?;
        match other {
            Some(pid) => Err(RuntimeError::AlreadyRunning {
                service: service.to_string(),
                prefix: self.prefix.clone(),
                pid,
            }),
            None => Ok(()),
        }
    }

    /// The IPC prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The iceoryx2 node.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The iceoryx2 service name of a topic: `[<prefix>/]uam/<topic>`.
    pub fn service_name(&self, topic: &str) -> String {
        service_name(&self.prefix, topic)
    }

    fn names(&self, topic: &str) -> Result<(ServiceName, String), RuntimeError> {
        let s = self.service_name(topic);
        let n: ServiceName = s
            .as_str()
            .try_into()
            .map_err(|_| RuntimeError::Name(s.clone()))?;
        Ok((n, s))
    }

    fn event(
        &self,
        name: &ServiceName,
        s: &str,
        max_publishers: usize,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, RuntimeError>
    {
        self.node
            .service_builder(name)
            .event()
            .max_nodes(MAX_NODES)
            .max_listeners(MAX_SUBSCRIBERS)
            .max_notifiers(max_publishers)
            .open_or_create()
            .map_err(|e| RuntimeError::ipc(format!("open event service {s}"), e))
    }

    fn pubsub<T: Message>(
        &self,
        name: &ServiceName,
        s: &str,
        max_publishers: usize,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        RuntimeError,
    > {
        let service = self
            .node
            .service_builder(name)
            .publish_subscribe::<T>()
            .max_nodes(MAX_NODES)
            .max_publishers(max_publishers)
            .max_subscribers(MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(BUFFER)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| RuntimeError::ipc(format!("open service {s} ({})", T::TYPE_NAME), e))?;
        // iceoryx2 opens an existing service that admits more publishers
        // than asked for: the one-publisher rule holds only if the service
        // itself says so, whoever created it.
        check_publishers(s, max_publishers, service.static_config().max_publishers())?;
        Ok(service)
    }

    /// A publisher on `topic`.
    pub fn publisher<T: Message>(&self, topic: &Topic<T>) -> Result<Publisher<T>, RuntimeError> {
        let (name, s) = self.names(topic.name())?;
        let max = max_publishers(topic);
        let publisher = self
            .pubsub::<T>(&name, &s, max)?
            .publisher_builder()
            .create()
            .map_err(|e| {
                if max == 1 {
                    RuntimeError::ipc(
                        format!("create publisher on {s} (an actuator topic: one publisher, and one is running)"),
                        e,
                    )
                } else {
                    RuntimeError::ipc(format!("create publisher on {s}"), e)
                }
            })?;
        let notifier = self
            .event(&name, &s, max)?
            .notifier_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("create notifier on {s}"), e))?;
        Ok(Publisher {
            publisher,
            notifier,
            seq: 0,
            topic: topic.name().to_string(),
        })
    }

    /// A subscriber on `topic`.
    pub fn subscriber<T: Message>(&self, topic: &Topic<T>) -> Result<Subscriber<T>, RuntimeError> {
        let (name, s) = self.names(topic.name())?;
        let max = max_publishers(topic);
        let service = self.pubsub::<T>(&name, &s, max)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(BUFFER)
            .create()
            .map_err(|e| RuntimeError::ipc(format!("create subscriber on {s}"), e))?;
        let listener = self
            .event(&name, &s, max)?
            .listener_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("create listener on {s}"), e))?;
        Ok(Subscriber {
            service,
            subscriber,
            listener,
            topic: topic.name().to_string(),
            errors: std::cell::Cell::new(0),
        })
    }
}

/// The iceoryx2 node name of service `service` (`planner`, ...) in the
/// stack with IPC prefix `prefix`: `uam-<service>`, or
/// `<prefix>/uam-<service>`. One live node of this name per stack.
pub fn node_name(prefix: &str, service: &str) -> String {
    if prefix.is_empty() {
        format!("uam-{service}")
    } else {
        format!("{prefix}/uam-{service}")
    }
}

/// The iceoryx2 service name of `topic` in the stack with IPC prefix `prefix`.
pub fn service_name(prefix: &str, topic: &str) -> String {
    if prefix.is_empty() {
        format!("uam/{topic}")
    } else {
        format!("{prefix}/uam/{topic}")
    }
}

/// A typed publisher: sends a copy of the message into shared memory, then
/// wakes the subscribers through the topic's event service.
pub struct Publisher<T: Message> {
    publisher: IoxPublisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    seq: u64,
    topic: String,
}

impl<T: Message> Publisher<T> {
    /// Sends `msg` with the next sequence number and wakes the subscribers.
    /// Returns the sequence number used.
    pub fn publish(&mut self, mut msg: T) -> Result<u64, RuntimeError> {
        let seq = self.send_quiet(&mut msg)?;
        self.notifier
            .notify()
            .map_err(|e| RuntimeError::ipc(format!("notify on {}", self.topic), e))?;
        Ok(seq)
    }

    /// Sends `msg` without waking anyone: for high-rate topics that readers
    /// poll (the sim clock).
    pub fn publish_quiet(&mut self, mut msg: T) -> Result<u64, RuntimeError> {
        self.send_quiet(&mut msg)
    }

    fn send_quiet(&mut self, msg: &mut T) -> Result<u64, RuntimeError> {
        let seq = self.seq;
        msg.header_mut().seq = seq;
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| RuntimeError::ipc(format!("loan on {}", self.topic), e))?;
        sample
            .write_payload(*msg)
            .send()
            .map_err(|e| RuntimeError::ipc(format!("send on {}", self.topic), e))?;
        self.seq += 1;
        Ok(seq)
    }

    /// The topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Messages sent so far.
    pub fn sent(&self) -> u64 {
        self.seq
    }
}

/// A received message and the monotonic time it was taken from shared memory.
#[derive(Debug, Clone, Copy)]
pub struct Received<T> {
    /// The message (a copy).
    pub msg: T,
    /// `CLOCK_MONOTONIC` at reception, ns.
    pub recv_ns: u64,
    /// A hash of the iceoryx2 id of the publisher that sent it (sequence
    /// numbers count per publisher).
    pub publisher: u64,
}

/// A typed subscriber with the listener that wakes its wait loop.
pub struct Subscriber<T: Message> {
    service: PubSubFactory<ipc::Service, T, ()>,
    subscriber: IoxSubscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
    topic: String,
    errors: std::cell::Cell<u64>,
}

impl<T: Message> Subscriber<T> {
    /// The next pending message, if any. A receive error (a publisher that
    /// died mid-connection) is counted and reads as "nothing".
    pub fn receive(&self) -> Option<Received<T>> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => {
                let mut h = DefaultHasher::new();
                sample.header().publisher_id().hash(&mut h);
                Some(Received {
                    msg: *sample.payload(),
                    recv_ns: mono_ns(),
                    publisher: h.finish(),
                })
            }
            Ok(None) => None,
            Err(_) => {
                self.errors.set(self.errors.get() + 1);
                None
            }
        }
    }

    /// Takes every pending message and returns the newest.
    pub fn latest(&self) -> Option<Received<T>> {
        let mut last = None;
        while let Some(m) = self.receive() {
            last = Some(m);
        }
        last
    }

    /// Clears pending wake-ups (the wait loop does this before it calls back).
    pub fn clear_wakeups(&self) {
        let _ = self.listener.try_wait(|_| {});
    }

    /// The listener, for attaching to a WaitSet.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Publishers connected to the topic now.
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// Subscribers connected to the topic now, this one included.
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// The topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Receive errors so far.
    pub fn errors(&self) -> u64 {
        self.errors.get()
    }
}
