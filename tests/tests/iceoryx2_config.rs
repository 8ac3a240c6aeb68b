//! The iceoryx2 config file installed with the units: every key is one
//! iceoryx2 0.10 knows (it ignores unknown keys silently), the global
//! section equals iceoryx2's built-in one (so a process without the file
//! still joins the same stack), and the publish-subscribe defaults match the
//! QoS uam-runtime sets on its ports.

use iceoryx2::config::Config;
use toml::{Table, Value};
use uam_system_tests::procs::repo_root;

fn shipped() -> (Table, Config) {
    let text = std::fs::read_to_string(repo_root().join("systemd/iceoryx2.toml")).unwrap();
    let table: Table = toml::from_str(&text).unwrap();
    let config: Config = toml::from_str(&text).unwrap();
    (table, config)
}

fn to_table(c: &Config) -> Table {
    Table::try_from(c).unwrap()
}

/// Asserts that every key of `file` is in `parsed` with the same value.
fn assert_known(file: &Table, parsed: &Table, path: &str) {
    for (k, v) in file {
        let at = format!("{path}{k}");
        let Some(p) = parsed.get(k) else {
            panic!("iceoryx2 0.10 does not know the key {at}");
        };
        match (v, p) {
            (Value::Table(f), Value::Table(p)) => assert_known(f, p, &format!("{at}.")),
            _ => assert_eq!(v, p, "{at}: the value does not survive parsing"),
        }
    }
}

#[test]
fn every_key_is_known_to_iceoryx2() {
    let (file, config) = shipped();
    assert_known(&file, &to_table(&config), "");
}

#[test]
fn the_file_sets_every_key_iceoryx2_has() {
    // Written out in full, so an operator sees every knob in one place.
    fn count(t: &Table) -> usize {
        t.values()
            .map(|v| match v {
                Value::Table(t) => count(t),
                _ => 1,
            })
            .sum()
    }
    let (file, _) = shipped();
    let all = to_table(&Config::default());
    assert_eq!(
        count(&file),
        count(&all),
        "keys in the file vs. in iceoryx2"
    );
}

#[test]
fn the_global_section_is_iceoryx2s_default() {
    let (_, config) = shipped();
    assert_eq!(config.global, Config::default().global);
}

#[test]
fn publish_subscribe_defaults_match_the_runtime() {
    let (_, config) = shipped();
    let ps = &config.defaults.publish_subscribe;
    assert_eq!(ps.max_subscribers, uam_runtime::MAX_SUBSCRIBERS);
    assert_eq!(ps.max_publishers, uam_runtime::MAX_PUBLISHERS);
    assert_eq!(ps.max_nodes, uam_runtime::MAX_NODES);
    assert_eq!(ps.subscriber_max_buffer_size, uam_runtime::BUFFER);
    assert_eq!(ps.publisher_history_size, 0);
    assert!(ps.enable_safe_overflow);
}
