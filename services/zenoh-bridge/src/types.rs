//! From a topic name to its message type, for code generic over the type.

use uam_msgs::{Message, Topic, topics};

/// Code run with the message type of a topic ([`with_type`]).
pub trait TypeVisitor {
    /// What it gives.
    type Out;
    /// Runs with `T`, the type of the topic, and the topic as this stack
    /// opens it (an actuator topic with its one-publisher limit).
    fn visit<T: Message>(self, topic: Topic<T>) -> Self::Out;
}

/// Runs `v` with the message type of `topic` (`health/*` included); `None`
/// for a name that is no topic of the stack.
pub fn with_type<V: TypeVisitor>(topic: &str, v: V) -> Option<V::Out> {
    macro_rules! dispatch {
        ($($(#[$doc:meta])* $field:ident, $c:ident, $t:ty, $name:literal, $kind:ident;)*) => {
            match topic {
                $($name => Some(v.visit(topics::$c)),)*
                t if t.starts_with("health/") && !t["health/".len()..].is_empty() => {
                    Some(v.visit(topics::health(&t["health/".len()..])))
                }
                _ => None,
            }
        };
    }
    uam_msgs::for_each_topic!(dispatch)
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Name;
    impl TypeVisitor for Name {
        type Out = (&'static str, usize);
        fn visit<T: Message>(self, _: Topic<T>) -> Self::Out {
            (T::TYPE_NAME, size_of::<T>())
        }
    }

    #[test]
    fn every_topic_has_its_type() {
        for t in topics::names() {
            let (name, _) = with_type(&t, Name).unwrap();
            assert_eq!(Some(name), topics::type_name_of(&t), "{t}");
        }
        assert_eq!(with_type("state", Name), Some(("uam::UamState", 624)));
        assert_eq!(
            with_type("health/anything", Name).map(|n| n.0),
            Some("uam::Health")
        );
        assert_eq!(with_type("nope", Name), None);
        assert_eq!(with_type("health/", Name), None);
    }
}
