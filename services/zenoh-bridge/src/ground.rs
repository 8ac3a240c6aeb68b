//! The receiving side of Zenoh, for ground tools and tests: every sample of
//! the stack's key expressions, checked for freshness and layout before it
//! is handed out. A stale sample is counted, never returned.

use std::time::Duration;

use uam_msgs::Message;
use zenoh::Session;
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

use crate::fresh::{Freshness, Verdict};
use crate::key;
use crate::session::{ZenohError, now_ns, stamp_ns};
use crate::stats::{Drop, Stats};
use crate::types::{TypeVisitor, with_type};
use crate::wire::{self, WireError};

/// A fresh sample of a topic of the stack.
#[derive(Debug, Clone)]
pub struct Arrival {
    /// The vehicle that sent it.
    pub vehicle: String,
    /// Its topic (`state`, `health/planner`).
    pub topic: String,
    /// The message's bytes (its fixed layout).
    pub payload: Vec<u8>,
    /// The layout attachment.
    pub attachment: Option<Vec<u8>>,
    /// Age at arrival (HLC), ns.
    pub age_ns: u64,
    /// When it was taken, on the session's HLC, ns since the Unix epoch.
    pub now_ns: u64,
}

impl Arrival {
    /// The message, if the sample carries a `T` this build reads.
    pub fn decode<T: Message>(&self) -> Result<T, WireError> {
        wire::decode(self.attachment.as_deref(), &self.payload)
    }
}

struct CheckLayout<'a>(&'a Option<Vec<u8>>, usize);

impl TypeVisitor for CheckLayout<'_> {
    type Out = Result<(), WireError>;
    fn visit<T: Message>(self, _: uam_msgs::Topic<T>) -> Self::Out {
        wire::check::<T>(self.0.as_deref())?;
        if self.1 != size_of::<T>() {
            return Err(WireError::Size {
                expected: size_of::<T>(),
                got: self.1,
            });
        }
        Ok(())
    }
}

/// A subscriber on key expressions of the stack, with the freshness rule.
pub struct Ground {
    session: Session,
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    freshness: Freshness,
    /// What was received and dropped, per `vehicle/topic`.
    pub stats: Stats,
}

impl Ground {
    /// Subscribes `session` to `expr` (`uam/**`, `uam/uav1/state`), keeping
    /// samples no older than `freshness` allows.
    pub fn new(session: Session, expr: &str, freshness: Freshness) -> Result<Self, ZenohError> {
        let subscriber = session
            .declare_subscriber(expr.to_string())
            .with(zenoh::handlers::FifoChannel::new(4096))
            .wait()
            .map_err(|e| ZenohError::session(format!("subscribe {expr}"), e))?;
        Ok(Ground {
            session,
            subscriber,
            freshness,
            stats: Stats::default(),
        })
    }

    /// The session.
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The next fresh, readable sample, waiting up to `timeout`; `None` when
    /// none came. Stale, future-stamped, unstamped and unreadable samples are
    /// counted in [`Ground::stats`] and skipped (the time they took counts
    /// against `timeout`).
    pub fn recv(&mut self, timeout: Duration) -> Option<Arrival> {
        let end = std::time::Instant::now() + timeout;
        loop {
            let left = end.saturating_duration_since(std::time::Instant::now());
            let sample = match self.subscriber.recv_timeout(left) {
                Ok(Some(s)) => s,
                _ => return None,
            };
            if let Some(a) = self.take(&sample) {
                return Some(a);
            }
        }
    }

    /// Checks one sample (at the time it is taken, which is at or after its
    /// arrival: never more lenient than at arrival).
    fn take(&mut self, sample: &Sample) -> Option<Arrival> {
        let Some((vehicle, topic)) = key::parse_key(sample.key_expr().as_str()) else {
            self.stats
                .dropped(sample.key_expr().as_str(), Drop::Refused);
            return None;
        };
        let name = format!("{vehicle}/{topic}");
        let now = now_ns(&self.session);
        let verdict = self.freshness.decide(sample.timestamp().map(stamp_ns), now);
        if let Some(why) = Drop::of(verdict) {
            self.stats.dropped(&name, why);
            return None;
        }
        let age_ns = match verdict {
            Verdict::Fresh(a) => a,
            _ => 0,
        };
        let attachment = sample.attachment().map(|a| a.to_bytes().into_owned());
        let payload = sample.payload().to_bytes().into_owned();
        let checked = with_type(topic, CheckLayout(&attachment, payload.len()))
            .unwrap_or_else(|| Err(WireError::UnknownTopic(topic.to_string())));
        if let Err(e) = checked {
            self.stats.dropped(&name, Drop::Layout);
            self.stats.last_error = Some(format!("{name}: {e}"));
            return None;
        }
        self.stats.delivered(&name, age_ns);
        Some(Arrival {
            vehicle: vehicle.to_string(),
            topic: topic.to_string(),
            payload,
            attachment,
            age_ns,
            now_ns: now,
        })
    }
}
