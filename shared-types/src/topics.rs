//! Topic names bound to their message types: the one place that says
//! "topic X carries type T" (DESIGN.md §2).

use crate::{Health, Message};
use std::borrow::Cow;
use std::marker::PhantomData;

/// A topic: a name under the stack's prefix, bound to the message type it carries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topic<T: Message> {
    name: Cow<'static, str>,
    single_publisher: bool,
    _msg: PhantomData<fn() -> T>,
}

impl<T: Message> Topic<T> {
    /// A topic with a fixed name.
    pub const fn new(name: &'static str) -> Self {
        Topic {
            name: Cow::Borrowed(name),
            single_publisher: false,
            _msg: PhantomData,
        }
    }

    /// An actuator topic: it admits a single publisher, so that no second
    /// planner or foreign client can command the vehicle next to the one
    /// that runs. Every side of the topic must open it with this limit.
    pub const fn actuator(name: &'static str) -> Self {
        Topic {
            name: Cow::Borrowed(name),
            single_publisher: true,
            _msg: PhantomData,
        }
    }

    /// A topic with a name made at run time (`health/<service>`).
    pub fn owned(name: String) -> Self {
        Topic {
            name: Cow::Owned(name),
            single_publisher: false,
            _msg: PhantomData,
        }
    }

    /// True for an actuator topic ([`Topic::actuator`]): one publisher at most.
    pub fn single_publisher(&self) -> bool {
        self.single_publisher
    }

    /// The topic name, without the stack's prefix (`mocap/body`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The iceoryx2 type name of the carried message.
    pub fn type_name(&self) -> &'static str {
        T::TYPE_NAME
    }
}

/// Calls the macro `$callback` with the table of the stack's fixed topics:
/// the one place that lists them. Each entry reads
///
/// ```text
/// #[doc = "..."] field, CONST, Type, "name", kind;
/// ```
///
/// - `field`: the topic's short name in per-topic tables (a recording's
///   field, a loss map's key in code);
/// - `CONST`: the [`Topic`] constant in [`topics`](crate::topics);
/// - `Type`: the message type, as a path that works anywhere;
/// - `"name"`: the topic name under the stack's prefix;
/// - `kind`: `new` (any number of publishers) or `actuator` (one publisher:
///   [`Topic::actuator`]).
///
/// Adding a topic is one line here; every table of the tools follows.
/// `health/<service>` is not in the table: its name is made at run time
/// ([`health`]).
///
/// ```
/// macro_rules! names {
///     ($($(#[$doc:meta])* $field:ident, $c:ident, $t:ty, $name:literal, $kind:ident;)*) => {
///         [$($name),*]
///     };
/// }
/// let names = uam_msgs::for_each_topic!(names);
/// assert_eq!(names.len(), uam_msgs::topics::ALL.len());
/// assert_eq!(names[0], "mocap/body");
/// ```
#[macro_export]
macro_rules! for_each_topic {
    ($callback:ident) => {
        $callback! {
            /// Body pose from motion capture, 120 Hz.
            mocap_body, MOCAP_BODY, $crate::MocapPose, "mocap/body", new;
            /// Target pose from motion capture, 120 Hz.
            mocap_target, MOCAP_TARGET, $crate::MocapPose, "mocap/target", new;
            /// Measured joint state, each bus cycle (100 Hz).
            joint_state, ARM_JOINT_STATE, $crate::JointState, "arm/joint_state", new;
            /// Autopilot telemetry in ENU/FLU, 50 Hz.
            autopilot, AUTOPILOT_STATE, $crate::AutopilotState, "autopilot/state", new;
            /// Fused UAM state, per body mocap sample.
            state, STATE, $crate::UamState, "state", new;
            /// Body-velocity reference, per state; a single publisher.
            body_ref, PLAN_BODY_VELOCITY, $crate::BodyVelocityRef, "plan/body_velocity", actuator;
            /// Joint-rate reference, per state; a single publisher.
            joint_ref, PLAN_JOINT_VELOCITY, $crate::JointVelocityRef, "plan/joint_velocity", actuator;
            /// Gripper command, on change and at 2 Hz; a single publisher.
            gripper, PLAN_GRIPPER, $crate::GripperCmd, "plan/gripper", actuator;
            /// Planner status, per state.
            status, PLAN_STATUS, $crate::PlannerStatus, "plan/status", new;
            /// Final traces of the sinks, per sink write.
            hops, TRACE_HOPS, $crate::HopTrace, "trace/hops", new;
            /// The simulator's clock, 1 kHz of sim time (published without a
            /// wake-up: readers poll it).
            clock, SIM_CLOCK, $crate::SimClock, "sim/clock", new;
            /// The simulator's ground truth (SITL only), with each mocap frame.
            truth, SIM_TRUTH, $crate::SimTruth, "sim/truth", new;
        }
    };
}

macro_rules! topic_consts {
    ($($(#[$doc:meta])* $field:ident, $c:ident, $t:ty, $name:literal, $kind:ident;)*) => {
        $(
            $(#[$doc])*
            pub const $c: Topic<$t> = Topic::$kind($name);
        )*

        /// The names and type names of every fixed topic, for tools that list
        /// or record them.
        pub const ALL: [(&str, &str); [$($name),*].len()] = [$(($name, <$t as Message>::TYPE_NAME)),*];
    };
}

for_each_topic!(topic_consts);

/// The health topic of a service (`health/estimator`, ...), 10 Hz.
pub fn health(service: &str) -> Topic<Health> {
    Topic::owned(format!("health/{service}"))
}

/// The services that publish health, by the name used in their topic
/// (`uam top` lists them, `uam sitl` records them; `mocap` only publishes
/// when `uam-mocap` runs, `recorder` when `uam-recorder` or `uam record`
/// runs).
pub const SERVICES: [&str; 8] = [
    "mocap",
    "estimator",
    "planner",
    "arm-driver",
    "mavlink-bridge",
    "simulator",
    "recorder",
    "zenoh-bridge",
];

/// Every topic name of the stack: the fixed topics and `health/<service>`
/// for each of [`SERVICES`].
pub fn names() -> Vec<String> {
    let mut v: Vec<String> = ALL.iter().map(|(n, _)| n.to_string()).collect();
    v.extend(SERVICES.iter().map(|s| format!("health/{s}")));
    v
}

/// True when topic pattern `pattern` selects `topic`: a name (`state`), or
/// a folder ending in `/*` (`plan/*`, `health/*`) for every topic under it.
pub fn matches(pattern: &str, topic: &str) -> bool {
    match pattern.strip_suffix("/*") {
        Some(prefix) => topic
            .strip_prefix(prefix)
            .is_some_and(|r| r.starts_with('/')),
        None => pattern == topic,
    }
}

/// A topic pattern that selects none of the stack's topics.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownTopic(pub String);

impl core::fmt::Display for UnknownTopic {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "`{}` is no topic of the stack", self.0)
    }
}

impl core::error::Error for UnknownTopic {}

/// The topics of [`names`] that `patterns` select ([`matches`]), in the
/// table's order (empty patterns: all); an error names the first pattern
/// that selects nothing.
pub fn select(patterns: &[String]) -> Result<Vec<String>, UnknownTopic> {
    let all = names();
    if patterns.is_empty() {
        return Ok(all);
    }
    if let Some(p) = patterns.iter().find(|p| !all.iter().any(|t| matches(p, t))) {
        return Err(UnknownTopic(p.clone()));
    }
    Ok(all
        .into_iter()
        .filter(|t| patterns.iter().any(|p| matches(p, t)))
        .collect())
}

/// The type name of the message `topic` carries (`health/...` included),
/// `None` for a name that is no topic of the stack.
pub fn type_name_of(topic: &str) -> Option<&'static str> {
    if topic.starts_with("health/") {
        return Some(<Health as Message>::TYPE_NAME);
    }
    ALL.iter().find(|(n, _)| *n == topic).map(|(_, t)| *t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_select_topics_and_an_unknown_one_is_named() {
        let all = select(&[]).unwrap();
        assert!(all.contains(&"state".to_string()));
        assert!(all.contains(&"health/zenoh-bridge".to_string()));
        let some = select(&["state".into(), "health/*".into()]).unwrap();
        assert_eq!(some.len(), 1 + SERVICES.len());
        assert!(!some.contains(&"plan/status".to_string()));
        assert_eq!(select(&["plan/*".into()]).unwrap().len(), 4);
        assert!(!matches("plan/*", "planner"));
        assert!(!matches("plan/*", "plan"));
        assert_eq!(select(&["stat".into()]), Err(UnknownTopic("stat".into())));
        assert_eq!(type_name_of("health/x"), Some("uam::Health"));
        assert_eq!(type_name_of("state"), Some("uam::UamState"));
        assert_eq!(type_name_of("nope"), None);
    }
}
