//! The envelope table of `docs/safety.md` says what `uam_msgs::envelope`
//! holds: one row per limit, with its key, its range and its unit.

use uam_msgs::envelope::{self as env, Limit};

/// The cells of the row of the "Envelopes" table whose key column names `key`.
fn row(doc: &str, key: &str) -> Vec<String> {
    let section = doc
        .split("\n## ")
        .find(|s| s.starts_with("Envelopes"))
        .expect("docs/safety.md has an Envelopes section");
    let needle = format!("`{key}`");
    let line = section
        .lines()
        .find(|l| l.split('|').nth(2).is_some_and(|c| c.contains(&needle)))
        .unwrap_or_else(|| panic!("no row for {key}"));
    line.split('|').map(|c| c.trim().to_string()).collect()
}

/// The limit as the table writes it.
fn written(l: Limit) -> String {
    if l.min == -l.max {
        let m = if l.max == std::f64::consts::PI {
            "π".to_string()
        } else {
            l.max.to_string()
        };
        format!("±{m}")
    } else if l.min == 0.0 && l.unit == "ms" {
        format!("≤ {}", l.max)
    } else {
        format!("{} to {}", l.min, l.max)
    }
}

#[test]
fn the_safety_table_matches_the_envelope_constants() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/safety.md");
    let doc = std::fs::read_to_string(path).expect("docs/safety.md");
    let cases: &[(&str, Limit)] = &[
        ("body.velocity_mps[0]", env::BODY_HORIZONTAL_VELOCITY_MPS),
        ("body.velocity_mps[2]", env::BODY_VERTICAL_VELOCITY_MPS),
        ("body.yaw_rate_radps", env::BODY_YAW_RATE_RADPS),
        ("arm.joints[i].velocity_radps", env::JOINT_VELOCITY_RADPS),
        ("arm.joints[i].limit_rad", env::JOINT_POSITION_RAD),
        ("rates.mocap_hz", env::MOCAP_RATE_HZ),
        ("rates.joint_state_hz", env::JOINT_STATE_RATE_HZ),
        ("rates.autopilot_hz", env::AUTOPILOT_RATE_HZ),
        ("mavlink.setpoint_rate_hz", env::SETPOINT_RATE_HZ),
        ("timeouts.mocap_ms", env::MOCAP_TIMEOUT_MS),
        ("timeouts.joint_state_ms", env::JOINT_STATE_TIMEOUT_MS),
        ("timeouts.autopilot_ms", env::AUTOPILOT_TIMEOUT_MS),
        ("timeouts.state_ms", env::STATE_TIMEOUT_MS),
        ("timeouts.reference_ms", env::REFERENCE_TIMEOUT_MS),
        ("timeouts.no_reference_ms", env::NO_REFERENCE_TIMEOUT_MS),
        ("timeouts.heartbeat_ms", env::HEARTBEAT_TIMEOUT_MS),
        ("timeouts.service_health_ms", env::SERVICE_HEALTH_TIMEOUT_MS),
        ("planner.k1[i]", env::TASK_GAIN_K1),
        ("planner.k2", env::TASK_GAIN_K2),
        ("planner.k3", env::TASK_GAIN_K3),
        ("planner.regularization", env::REGULARIZATION),
        ("planner.period_s", env::PLANNER_PERIOD_S),
    ];
    for &(key, l) in cases {
        let cells = row(&doc, key);
        // | quantity | key | limit | unit | why | enforced by |
        assert_eq!(cells[3], written(l), "{key}: limit column");
        assert_eq!(cells[4], l.unit, "{key}: unit column");
    }
    let cells = row(&doc, "planner.hard_limit_gain");
    assert_eq!(cells[3], "(0, 1]");
    assert_eq!(env::HARD_LIMIT_GAIN.max, 1.0);
}
