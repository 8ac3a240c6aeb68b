//! A SITL run's recording: every message of every topic, as received by the
//! launcher, with its monotonic receive time.

use crate::mcap::decode_json;
use serde::Serialize;
use std::collections::BTreeMap;
use uam_msgs::{Health, Message, topics};

/// One recorded message and the launcher's `CLOCK_MONOTONIC` at reception.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rec<T> {
    /// Monotonic receive time, ns.
    pub log_ns: u64,
    /// The message.
    pub msg: T,
}

/// What [`Recording::visit`] calls for each topic of a recording.
pub trait Visit<'a> {
    /// The messages `recs` of the topic called `name`, in order of
    /// reception.
    fn topic<T: Message + Serialize + schemars::JsonSchema>(
        &mut self,
        name: &str,
        recs: &'a [Rec<T>],
    );
}

macro_rules! recording {
    ($($(#[$doc:meta])* $field:ident, $c:ident, $t:ty, $name:literal, $kind:ident;)*) => {
        /// Every topic of a run, in order of reception: one list per fixed
        /// topic of [`uam_msgs::for_each_topic`], and the health topics by
        /// service.
        #[derive(Debug, Clone, Default)]
        pub struct Recording {
            $(
                #[doc = concat!("`", $name, "`.")]
                pub $field: Vec<Rec<$t>>,
            )*
            /// `health/<service>`, by service.
            pub health: BTreeMap<String, Vec<Rec<Health>>>,
        }

        impl Recording {
            /// Number of messages recorded.
            pub fn len(&self) -> usize {
                0 $(+ self.$field.len())*
                    + self.health.values().map(Vec::len).sum::<usize>()
            }

            /// Calls `v` with the messages of every topic: the fixed topics
            /// in the table's order, then `health/<service>` by service.
            pub fn visit<'a>(&'a self, v: &mut impl Visit<'a>) {
                $( v.topic($name, &self.$field); )*
                for (service, recs) in &self.health {
                    v.topic(topics::health(service).name(), recs);
                }
            }

            /// Appends a message of the topic called `name`, decoded from
            /// its JSON form (`null` read as NaN), received at `log_ns`. `Ok(false)` when `name`
            /// is no topic of the stack (the message is skipped).
            pub fn push_json(
                &mut self,
                name: &str,
                log_ns: u64,
                json: &[u8],
            ) -> anyhow::Result<bool> {
                match name {
                    $( $name => self.$field.push(Rec { log_ns, msg: decode_json(json)? }), )*
                    n => match n.strip_prefix("health/") {
                        Some(service) if !service.is_empty() => {
                            let msg = decode_json(json)?;
                            self.health
                                .entry(service.to_string())
                                .or_default()
                                .push(Rec { log_ns, msg });
                        }
                        _ => return Ok(false),
                    },
                }
                Ok(true)
            }
        }
    };
}

uam_msgs::for_each_topic!(recording);

impl Recording {
    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
