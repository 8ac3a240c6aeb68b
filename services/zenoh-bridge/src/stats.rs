//! The bridge's counts: per topic, per drop reason, the link, the age.

use std::collections::BTreeMap;

use uam_msgs::counters;

use crate::fresh::Verdict;

/// Why an inbound or outbound sample went nowhere.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Drop {
    /// Older than `max_age_ms` at arrival.
    Stale,
    /// Stamped in the future beyond the margin.
    Future,
    /// Without a timestamp.
    Unstamped,
    /// Unknown type or layout, or a malformed payload.
    Layout,
    /// A topic that may not come in, or one nobody subscribed.
    Refused,
    /// A put to Zenoh or a publish to shared memory failed.
    Failed,
}

impl Drop {
    /// Every reason, in the order health shows them.
    pub const ALL: [Drop; 6] = [
        Drop::Stale,
        Drop::Future,
        Drop::Unstamped,
        Drop::Layout,
        Drop::Refused,
        Drop::Failed,
    ];

    /// The reason's name.
    pub fn name(self) -> &'static str {
        match self {
            Drop::Stale => "stale",
            Drop::Future => "future",
            Drop::Unstamped => "unstamped",
            Drop::Layout => "layout",
            Drop::Refused => "refused",
            Drop::Failed => "failed",
        }
    }

    /// The drop reason of a verdict, `None` for a fresh sample.
    pub fn of(v: Verdict) -> Option<Drop> {
        match v {
            Verdict::Fresh(_) => None,
            Verdict::Stale(_) => Some(Drop::Stale),
            Verdict::Future(_) => Some(Drop::Future),
            Verdict::Unstamped => Some(Drop::Unstamped),
        }
    }
}

/// One topic's counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TopicCounts {
    /// Samples sent to Zenoh.
    pub out: u64,
    /// Samples received and delivered.
    pub delivered: u64,
    /// Samples dropped, any reason.
    pub dropped: u64,
}

/// Everything the bridge counts since start.
#[derive(Debug, Clone, Default)]
pub struct Stats {
    /// Per topic (`uav2/state` for inbound, `state` for outbound).
    pub topics: BTreeMap<String, TopicCounts>,
    /// Per drop reason.
    pub drops: BTreeMap<Drop, u64>,
    /// Other sessions connected now.
    pub linked: u64,
    /// Age of the newest delivered inbound sample at arrival, ns.
    pub age_ns: Option<u64>,
    /// The last refusal, for the health detail.
    pub last_error: Option<String>,
}

impl Stats {
    /// Counts a sample sent out on `topic`.
    pub fn sent(&mut self, topic: &str) {
        self.topic(topic).out += 1;
    }

    /// Counts a sample of `topic` delivered, `age_ns` old at arrival.
    pub fn delivered(&mut self, topic: &str, age_ns: u64) {
        self.topic(topic).delivered += 1;
        self.age_ns = Some(age_ns);
    }

    /// Counts a sample of `topic` dropped for `why`.
    pub fn dropped(&mut self, topic: &str, why: Drop) {
        self.topic(topic).dropped += 1;
        *self.drops.entry(why).or_default() += 1;
    }

    fn topic(&mut self, topic: &str) -> &mut TopicCounts {
        if !self.topics.contains_key(topic) {
            self.topics
                .insert(topic.to_string(), TopicCounts::default());
        }
        self.topics.get_mut(topic).expect("inserted above")
    }

    /// Drops for `why` so far.
    pub fn drops_for(&self, why: Drop) -> u64 {
        self.drops.get(&why).copied().unwrap_or(0)
    }

    /// The health counters.
    pub fn counters(&self) -> counters::ZenohBridge {
        let sum = |f: fn(&TopicCounts) -> u64| self.topics.values().map(f).sum();
        counters::ZenohBridge {
            sent: sum(|t| t.out),
            received: sum(|t| t.delivered),
            stale: self.drops_for(Drop::Stale),
            bad_time: self.drops_for(Drop::Future) + self.drops_for(Drop::Unstamped),
            bad_layout: self.drops_for(Drop::Layout),
            other: self.drops_for(Drop::Refused) + self.drops_for(Drop::Failed),
            linked: self.linked,
            age_us: self.age_ns.map_or(0, |a| a / 1000),
        }
    }

    /// The health detail: the link, then each topic's counts
    /// (`state 1200/0/0` = out/in/dropped), as many as fit.
    pub fn detail(&self) -> String {
        let mut s = if self.linked == 0 {
            "no link".to_string()
        } else {
            format!("linked to {}", self.linked)
        };
        if let Some(e) = &self.last_error {
            s.push_str("; ");
            s.push_str(e);
        }
        for (t, c) in &self.topics {
            s.push_str(&format!("; {t} {}/{}/{}", c.out, c.delivered, c.dropped));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_add_up_by_topic_and_by_reason() {
        let mut s = Stats::default();
        s.sent("state");
        s.sent("state");
        s.delivered("uav2/state", 3_000);
        s.dropped("uav2/state", Drop::Stale);
        s.dropped("uav2/state", Drop::Layout);
        s.dropped("uav2/x", Drop::Future);
        let c = s.counters();
        assert_eq!(
            (c.sent, c.received, c.stale, c.bad_layout, c.bad_time),
            (2, 1, 1, 1, 1)
        );
        assert_eq!(c.age_us, 3);
        assert_eq!(s.topics["uav2/state"].dropped, 2);
        assert!(s.detail().starts_with("no link; "), "{}", s.detail());
        assert!(s.detail().contains("state 2/0/0"));
        assert_eq!(Drop::of(Verdict::Stale(1)), Some(Drop::Stale));
        assert_eq!(Drop::of(Verdict::Fresh(1)), None);
    }
}
