//! Type-erased read-only taps on the stack's topics, for `uam echo`, `uam top`
//! and `uam trace live`.
//!
//! A [`Tap`] is an iceoryx2 subscriber plus the topic's wake-up listener,
//! opened with exactly the quality of service of `uam-runtime`'s ports, so
//! that it joins a running stack (or waits for one) without disturbing it.
//! Unlike the runtime's subscriber it reports which publisher sent each
//! sample, so that sequence gaps can be counted per publisher.

use anyhow::{Context, Result, bail};
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use std::any::Any;
use uam_msgs::{Message, Topic, topics};
use uam_runtime::{Ipc, Subscriber};

/// A received message, type-erased: it can print itself and be downcast.
pub trait Erased: Any {
    /// The message as JSON (its serde form).
    fn to_json(&self) -> serde_json::Value;
    /// The message as `Any`, for downcasting to its type.
    fn as_any(&self) -> &dyn Any;
}

impl<T: Message + serde::Serialize> Erased for T {
    fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// Where a sample came from and when it arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Meta {
    /// `CLOCK_MONOTONIC` when the sample was taken, ns.
    pub recv_ns: u64,
    /// The header's sequence number (per publisher).
    pub seq: u64,
    /// The header's sample time, ns.
    pub stamp_ns: u64,
    /// A hash of the iceoryx2 publisher id.
    pub publisher: u64,
}

/// A subscriber on one topic, of any message type.
pub trait Tap {
    /// The topic name (without prefix).
    fn topic(&self) -> &str;
    /// The listener that wakes a WaitSet when the topic gets a sample.
    fn listener(&self) -> &Listener<ipc::Service>;
    /// Takes every pending sample, oldest first.
    fn drain(&self, f: &mut dyn FnMut(&dyn Erased, Meta));
    /// Publishers connected to the topic.
    fn publishers(&self) -> usize;
    /// Subscribers connected to the topic, this tap excluded.
    fn subscribers(&self) -> usize;
}

struct TypedTap<T: Message> {
    sub: Subscriber<T>,
}

impl<T: Message + serde::Serialize> Tap for TypedTap<T> {
    fn topic(&self) -> &str {
        self.sub.topic()
    }
    fn listener(&self) -> &Listener<ipc::Service> {
        self.sub.listener()
    }
    fn drain(&self, f: &mut dyn FnMut(&dyn Erased, Meta)) {
        self.sub.clear_wakeups();
        while let Some(r) = self.sub.receive() {
            let meta = Meta {
                recv_ns: r.recv_ns,
                seq: r.msg.header().seq,
                stamp_ns: r.msg.header().stamp_ns,
                publisher: r.publisher,
            };
            f(&r.msg, meta);
        }
    }
    fn publishers(&self) -> usize {
        self.sub.publishers()
    }
    fn subscribers(&self) -> usize {
        self.sub.subscribers().saturating_sub(1)
    }
}

/// A tap on `topic`, opened with the runtime's own QoS, so that a tap
/// always joins the stack's services.
fn typed<T: Message + serde::Serialize>(ipc: &Ipc, topic: &Topic<T>) -> Result<Box<dyn Tap>> {
    let sub = ipc
        .subscriber(topic)
        .with_context(|| format!("tap {}", topic.name()))?;
    Ok(Box::new(TypedTap { sub }))
}

/// Every fixed topic name of the stack (`topics::ALL`).
pub fn fixed_topics() -> Vec<&'static str> {
    topics::ALL.iter().map(|(n, _)| *n).collect()
}

/// A tap on the topic called `name`: any fixed topic or `health/<service>`.
pub fn open(ipc: &Ipc, name: &str) -> Result<Box<dyn Tap>> {
    macro_rules! lookup {
        ($($(#[$doc:meta])* $field:ident, $c:ident, $t:ty, $name:literal, $kind:ident;)*) => {
            match name {
                $( $name => typed(ipc, &topics::$c), )*
        n if n.starts_with("health/") && n.len() > "health/".len() => {
            typed(ipc, &topics::health(&n["health/".len()..]))
        }
        _ => bail!(
            "unknown topic `{name}`; known: {}, health/<service>",
            fixed_topics().join(", ")
        ),
            }
        };
    }
    uam_msgs::for_each_topic!(lookup)
}

/// The iceoryx2 view of a tool on the stack with IPC prefix `prefix`: its
/// node is named `tool:uam-<what>-<pid>`, never the node name of a service
/// of any stack (see [`uam_runtime::node_name`]).
pub fn tool_node(what: &str, prefix: &str) -> Result<Ipc> {
    let name = format!("tool:uam-{what}-{}", std::process::id());
    Ipc::new(&name, prefix).context("is /dev/shm writable?")
}

/// Names of the services of the stack with IPC prefix `prefix` that run
/// now, from the live iceoryx2 nodes (`<prefix>/uam-<service>`).
///
/// Reads the node list only. Listing the services instead would open each
/// one's shared memory, and one torn by a killed process of any stack on
/// the machine would block the listing.
pub fn discover_health(ipc: &Ipc) -> Vec<String> {
    let prefix = ipc.prefix();
    let mut out = Vec::new();
    let _ = Node::<ipc::Service>::list(ipc.node().config(), |state| {
        if let NodeState::Alive(view) = state
            && let Some(d) = view.details()
            && let Some(svc) = service_of_node(d.name().as_str(), prefix)
            && !out.iter().any(|o| o == svc)
        {
            out.push(svc.to_string());
        }
        CallbackProgression::Continue
    });
    out.sort();
    out
}

/// The service a node named `node` runs in the stack with IPC prefix
/// `prefix`, if it is one of that stack's service nodes.
fn service_of_node<'a>(node: &'a str, prefix: &str) -> Option<&'a str> {
    let head = uam_runtime::node_name(prefix, "");
    let svc = node.strip_prefix(head.as_str())?;
    (!svc.is_empty() && svc.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-')).then_some(svc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_of_the_table_opens() {
        let prefix = uam_test_support::unique_prefix("taptest");
        let ipc = tool_node("taptest", &prefix).unwrap();
        for name in fixed_topics() {
            let t = open(&ipc, name).unwrap();
            assert_eq!(t.topic(), name);
            assert_eq!(t.publishers(), 0);
            assert_eq!(t.subscribers(), 0);
        }
        assert!(open(&ipc, "health/planner").is_ok());
        assert!(open(&ipc, "health/").is_err());
        assert!(open(&ipc, "bogus").is_err());
    }

    #[test]
    fn only_service_nodes_of_the_prefix_are_services() {
        assert_eq!(service_of_node("uam-planner", ""), Some("planner"));
        assert_eq!(
            service_of_node("p1/uam-arm-driver", "p1"),
            Some("arm-driver")
        );
        assert_eq!(service_of_node("p1/uam-planner", ""), None);
        assert_eq!(service_of_node("p2/uam-planner", "p1"), None);
        assert_eq!(service_of_node("tool:uam-top-42", ""), None);
        assert_eq!(service_of_node("p1/uam-", "p1"), None);
        assert_eq!(service_of_node("p1/uam-x/y", "p1"), None);
    }

    #[test]
    fn a_live_service_node_is_discovered() {
        let prefix = uam_test_support::unique_prefix("tapdisc");
        let svc =
            uam_runtime::Ipc::new(&uam_runtime::node_name(&prefix, "estimator"), &prefix).unwrap();
        let tool = tool_node("taptest-disc", &prefix).unwrap();
        assert_eq!(discover_health(&tool), vec!["estimator".to_string()]);
        drop(svc);
        assert!(discover_health(&tool).is_empty());
    }
}
