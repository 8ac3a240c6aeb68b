//! A subscriber per recorded topic, each message turned into an [`Item`]
//! (JSON, with its channel's JSON Schema).

use std::any::Any;
use std::sync::Arc;

use serde::Serialize;
use uam_msgs::{Message, Topic, topics};
use uam_runtime::{Input, Ipc, Received, Subscriber};

use crate::writer::Writer;
use crate::{ChannelSpec, Item, RecorderError};

/// What a drained message goes to.
pub struct Drain<'a> {
    /// Takes each message (as an [`Item`], and a copy for its view).
    pub writer: &'a mut Writer,
    /// Sees each typed message (`&dyn Any` of the message type) and its
    /// receive time, before it is queued: for live displays.
    pub observe: &'a mut dyn FnMut(&dyn Any, u64),
}

impl Drain<'_> {
    fn take<T: Message + Serialize + schemars::JsonSchema + 'static>(
        &mut self,
        channel: &Arc<ChannelSpec>,
        r: &Received<T>,
        counted: bool,
    ) {
        (self.observe)(&r.msg, r.recv_ns);
        self.writer.push_view(&r.msg, r.recv_ns);
        let mut it = item_of(channel, r);
        it.counted = counted;
        self.writer.push(it);
    }
}

/// Drains `tap` into `writer`, showing each message to `observe`.
pub fn drain(tap: &dyn Tap, writer: &mut Writer, observe: &mut dyn FnMut(&dyn Any, u64)) {
    tap.drain(&mut Drain { writer, observe });
}

/// One recorded topic.
pub trait Tap {
    /// Its topic.
    fn topic(&self) -> &str;
    /// The subscriber, to wait on (`None`: a topic without wake-ups, such
    /// as `sim/clock`, that [`Tap::drain`] samples).
    fn input(&self) -> Option<&dyn Input>;
    /// Takes every message that arrived.
    fn drain(&self, out: &mut Drain<'_>);
}

/// The channel of a stack topic of type `T`.
pub fn channel_of<T: Message + Serialize + schemars::JsonSchema>(topic: &str) -> Arc<ChannelSpec> {
    Arc::new(ChannelSpec {
        topic: topic.to_string(),
        schema_name: T::TYPE_NAME.to_string(),
        schema: serde_json::to_vec(&uam_record::mcap::json_schema::<T>()).unwrap_or_default(),
    })
}

struct TapOf<T: Message> {
    sub: Subscriber<T>,
    channel: Arc<ChannelSpec>,
    /// Sampled with `latest()` rather than drained (no wake-ups).
    sampled: bool,
    last_seq: std::cell::Cell<Option<u64>>,
}

fn item_of<T: Message + Serialize>(channel: &Arc<ChannelSpec>, r: &Received<T>) -> Item {
    let h = r.msg.header();
    Item {
        channel: Arc::clone(channel),
        recv_ns: r.recv_ns,
        publisher: r.publisher,
        seq: h.seq,
        stamp_ns: h.stamp_ns,
        json: serde_json::to_vec(&r.msg).unwrap_or_default(),
        counted: true,
    }
}

impl<T: Message + Serialize + schemars::JsonSchema + 'static> Tap for TapOf<T> {
    fn topic(&self) -> &str {
        &self.channel.topic
    }
    fn input(&self) -> Option<&dyn Input> {
        (!self.sampled).then_some(&self.sub as &dyn Input)
    }
    fn drain(&self, out: &mut Drain<'_>) {
        if self.sampled {
            if let Some(r) = self.sub.latest()
                && self.last_seq.replace(Some(r.msg.header().seq)) != Some(r.msg.header().seq)
            {
                // Sampled: gaps are by design, not losses.
                out.take(&self.channel, &r, false);
            }
            return;
        }
        while let Some(r) = self.sub.receive() {
            out.take(&self.channel, &r, true);
        }
    }
}

fn tap<T: Message + Serialize + schemars::JsonSchema + 'static>(
    ipc: &Ipc,
    t: &Topic<T>,
) -> Result<Box<dyn Tap>, RecorderError> {
    Ok(Box::new(TapOf {
        sub: ipc.subscriber(t)?,
        channel: channel_of::<T>(t.name()),
        sampled: t.name() == topics::SIM_CLOCK.name(),
        last_seq: std::cell::Cell::new(None),
    }))
}

/// Every topic name the recorder knows: the fixed topics and
/// `health/<service>`.
pub fn all_topics() -> Vec<String> {
    topics::names()
}

/// The topics `patterns` select (`state`, `plan/*`, `health/*`; empty:
/// all); an error names a pattern that selects nothing.
pub fn select(patterns: &[String]) -> Result<Vec<String>, RecorderError> {
    topics::select(patterns).map_err(|e| RecorderError::UnknownTopic(e.0))
}

/// A tap for each of `names` (from [`select`]).
pub fn taps(ipc: &Ipc, names: &[String]) -> Result<Vec<Box<dyn Tap>>, RecorderError> {
    macro_rules! fixed {
        ($($(#[$doc:meta])* $field:ident, $c:ident, $t:ty, $name:literal, $kind:ident;)*) => {{
            let mut v: Vec<Box<dyn Tap>> = Vec::new();
            $(
                if names.iter().any(|n| n == $name) {
                    v.push(tap(ipc, &topics::$c)?);
                }
            )*
            v
        }};
    }
    let mut v = uam_msgs::for_each_topic!(fixed);
    for s in topics::SERVICES {
        let t = topics::health(s);
        if names.iter().any(|n| n == t.name()) {
            v.push(tap(ipc, &t)?);
        }
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_select_topics_and_an_unknown_one_is_named() {
        let all = select(&[]).unwrap();
        assert!(all.contains(&"state".to_string()));
        assert!(all.contains(&"health/planner".to_string()));
        let some = select(&["state".into(), "health/*".into()]).unwrap();
        assert!(some.contains(&"state".to_string()));
        assert!(some.contains(&"health/recorder".to_string()));
        assert!(!some.contains(&"plan/status".to_string()));
        let plan = select(&["plan/*".into()]).unwrap();
        assert_eq!(plan.len(), 4, "{plan:?}");
        match select(&["stat".into()]) {
            Err(RecorderError::UnknownTopic(t)) => assert_eq!(t, "stat"),
            other => panic!("{other:?}"),
        }
    }
}
