//! The airframe's `[zenoh]` table turned into what the bridge does.

use uam_config::{Zenoh, ZenohMode};
use uam_msgs::topics;

use crate::fresh::Freshness;

/// How far in the future a sample's stamp may be (the machines' clock
/// offset it tolerates), ms.
pub const FUTURE_MS: f64 = 100.0;

/// What can be wrong with the `[zenoh]` table beyond its own rules.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SettingsError {
    /// A `zenoh.publish` pattern selects nothing.
    #[error("zenoh.publish: {0}")]
    Publish(uam_msgs::topics::UnknownTopic),
}

/// One `zenoh.subscribe` entry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Inbound {
    /// A vehicle name, or `*`.
    pub vehicle: String,
    /// A topic pattern (`state`, `health/*`).
    pub topic: String,
}

/// The bridge's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// This vehicle's name.
    pub vehicle: String,
    /// The topics sent out.
    pub publish: Vec<String>,
    /// What may come in.
    pub subscribe: Vec<Inbound>,
    /// The freshness rule at arrival.
    pub freshness: Freshness,
    /// The table, for the Zenoh configuration.
    pub zenoh: Zenoh,
}

impl Settings {
    /// The settings of a validated `[zenoh]` table.
    pub fn new(z: &Zenoh) -> Result<Self, SettingsError> {
        Ok(Settings {
            vehicle: z.vehicle.clone(),
            publish: topics::select(&z.publish).map_err(SettingsError::Publish)?,
            subscribe: z
                .subscribe
                .iter()
                .filter_map(|s| s.split_once('/'))
                .map(|(v, t)| Inbound {
                    vehicle: v.to_string(),
                    topic: t.to_string(),
                })
                .collect(),
            freshness: Freshness::new(z.max_age_ms, FUTURE_MS),
            zenoh: z.clone(),
        })
    }

    /// True when `topic` of `vehicle` may come in: a `subscribe` entry names
    /// it, it is not this vehicle's, and the safety rule allows it
    /// ([`Zenoh::inbound_refusal`]). The bridge checks every sample, not
    /// only the key expression it subscribed to.
    pub fn admits(&self, vehicle: &str, topic: &str) -> bool {
        vehicle != self.vehicle
            && Zenoh::inbound_refusal(topic).is_none()
            && self.subscribe.iter().any(|s| {
                (s.vehicle == "*" || s.vehicle == vehicle) && topics::matches(&s.topic, topic)
            })
    }
}

/// How often a lost `connect` endpoint is tried again, ms: from
/// [`RETRY_INIT_MS`] doubling up to this. Zenoh's default (1 s doubling to
/// 4 s) can leave a link that a cut longer than the 10 s lease closed
/// down for up to 4 s after the network is back.
pub const RETRY_MAX_MS: u64 = 1000;
/// The first wait before a lost `connect` endpoint is tried again, ms.
pub const RETRY_INIT_MS: u64 = 250;

/// The keys (Zenoh configuration paths) and JSON5 values the bridge sets
/// over the defaults or over `zenoh.config_file`: the mode, the endpoints,
/// and timestamping on (every sample then carries its HLC time). Without a
/// `config_file`, also the connect retry ([`RETRY_INIT_MS`] to
/// [`RETRY_MAX_MS`]); a `config_file` keeps its own.
pub fn config_overrides(z: &Zenoh) -> Vec<(&'static str, String)> {
    let list = |v: &[String]| {
        let items: Vec<String> = v.iter().map(|e| format!("{e:?}")).collect();
        format!("[{}]", items.join(", "))
    };
    let mode = match z.mode {
        ZenohMode::Peer => "peer",
        ZenohMode::Client => "client",
    };
    let mut out = vec![
        ("mode", format!("{mode:?}")),
        ("timestamping/enabled", "true".to_string()),
    ];
    if !z.connect.is_empty() {
        out.push(("connect/endpoints", list(&z.connect)));
    }
    if !z.listen.is_empty() {
        out.push(("listen/endpoints", list(&z.listen)));
    }
    if z.config_file.is_empty() {
        out.push((
            "connect/retry",
            format!(
                "{{ period_init_ms: {RETRY_INIT_MS}, period_max_ms: {RETRY_MAX_MS}, period_increase_factor: 2 }}"
            ),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_table_publishes_the_telemetry_and_admits_nothing() {
        let s = Settings::new(&Zenoh::default()).unwrap();
        assert!(s.publish.contains(&"state".to_string()));
        assert!(s.publish.contains(&"health/planner".to_string()));
        assert!(s.publish.contains(&"autopilot/state".to_string()));
        assert!(
            !s.publish
                .iter()
                .any(|t| t.starts_with("plan/") && t != "plan/status")
        );
        assert!(!s.publish.contains(&"sim/clock".to_string()));
        assert!(!s.admits("uav2", "state"));
        assert_eq!(s.freshness.max_age_ns, 500_000_000);
    }

    #[test]
    fn inbound_needs_an_entry_another_vehicle_and_a_safe_topic() {
        let z = Zenoh {
            vehicle: "uav1".into(),
            subscribe: vec!["uav2/state".into(), "*/health/*".into()],
            ..Zenoh::default()
        };
        let s = Settings::new(&z).unwrap();
        assert!(s.admits("uav2", "state"));
        assert!(!s.admits("uav3", "state"));
        assert!(s.admits("uav3", "health/planner"));
        assert!(
            !s.admits("uav1", "health/planner"),
            "own topics never come back"
        );
        // Not even a wildcard entry lets a command in.
        let z = Zenoh {
            subscribe: vec!["uav2/plan/*".into()],
            ..Zenoh::default()
        };
        assert!(
            !Settings::new(&z)
                .unwrap()
                .admits("uav2", "plan/body_velocity")
        );
    }

    #[test]
    fn the_zenoh_configuration_gets_the_mode_the_endpoints_and_timestamps() {
        let z = Zenoh {
            mode: ZenohMode::Client,
            connect: vec!["tcp/10.0.0.1:7447".into()],
            ..Zenoh::default()
        };
        let o = config_overrides(&z);
        assert!(o.contains(&("mode", "\"client\"".into())));
        assert!(o.contains(&("timestamping/enabled", "true".into())));
        assert!(o.contains(&("connect/endpoints", "[\"tcp/10.0.0.1:7447\"]".into())));
        assert!(!o.iter().any(|(k, _)| *k == "listen/endpoints"));
        // Lost endpoints are tried again at least once a second, unless a
        // configuration file says otherwise.
        let retry = o.iter().find(|(k, _)| *k == "connect/retry").unwrap();
        assert!(retry.1.contains("period_max_ms: 1000"), "{}", retry.1);
        let with_file = Zenoh {
            config_file: "/etc/uam/zenoh.json5".into(),
            ..z
        };
        assert!(
            !config_overrides(&with_file)
                .iter()
                .any(|(k, _)| *k == "connect/retry")
        );
    }
}
