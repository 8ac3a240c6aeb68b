//! Key expressions: `uam/<vehicle>/<topic>`.

/// The first chunk of every key expression of the stack.
pub const ROOT: &str = "uam";

/// The key expression of `topic` of `vehicle`: `uam/<vehicle>/<topic>`.
pub fn key_expr(vehicle: &str, topic: &str) -> String {
    format!("{ROOT}/{vehicle}/{topic}")
}

/// The key expression of every topic of `vehicle` (`*`: every vehicle).
pub fn vehicle_expr(vehicle: &str) -> String {
    format!("{ROOT}/{vehicle}/**")
}

/// The key expression a `zenoh.subscribe` entry `<vehicle>/<pattern>`
/// subscribes to: `plan/*` becomes `plan/*`, `health/*` every service's
/// health, a name itself.
pub fn subscribe_expr(entry: &str) -> String {
    format!("{ROOT}/{entry}")
}

/// The vehicle and the topic of a key expression of the stack.
pub fn parse_key(key: &str) -> Option<(&str, &str)> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    let (vehicle, topic) = rest.split_once('/')?;
    (!vehicle.is_empty() && !topic.is_empty()).then_some((vehicle, topic))
}

/// The local topic under which an inbound `topic` of `vehicle` is
/// republished: `remote/<vehicle>/<topic>` (no onboard service reads it).
pub fn remote_topic(vehicle: &str, topic: &str) -> String {
    format!("remote/{vehicle}/{topic}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_name_the_vehicle_and_the_topic_and_come_back() {
        let k = key_expr("uav1", "health/planner");
        assert_eq!(k, "uam/uav1/health/planner");
        assert_eq!(parse_key(&k), Some(("uav1", "health/planner")));
        assert_eq!(parse_key("uam/uav1"), None);
        assert_eq!(parse_key("other/uav1/state"), None);
        assert_eq!(parse_key("uamx/uav1/state"), None);
        assert_eq!(subscribe_expr("*/health/*"), "uam/*/health/*");
        assert_eq!(vehicle_expr("*"), "uam/*/**");
        assert_eq!(remote_topic("uav2", "state"), "remote/uav2/state");
    }
}
