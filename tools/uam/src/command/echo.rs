//! `uam echo TOPIC [--json] [--ipc-prefix P] [--count N]`: decode and print
//! messages as they arrive.
//!
//! TOPIC is any topic of the stack (`mocap/body`, `state`, `plan/status`,
//! `trace/hops`, ...) or `health/<service>`. The command sleeps on an
//! iceoryx2 WaitSet until the topic's wake-up event fires (no busy polling;
//! a 50 ms interval also collects topics published without a wake-up, such
//! as `sim/clock`, whose buffer then holds the newest samples only).
//!
//! Output: with `--json` one JSON object per message and line (the
//! message's serde form: `{"header": {"seq", "stamp_ns", "trace": {...}},
//! ...fields}`); without it, a `--- TOPIC seq N stamp_ns T` line followed
//! by the message as indented JSON. A `health/<service>` message also gets
//! `counters_named`, its counters by the service's names
//! ([`uam_msgs::counters::names`]). Ends after `--count N` messages, on
//! Ctrl-C or SIGTERM, or when stdout is closed.
//!
//! `--zenoh ENDPOINT VEHICLE/TOPIC` (with the feature `zenoh`) prints a
//! vehicle's topic as its Zenoh bridge sends it, with no shared memory on
//! this machine; samples older than `--max-age-ms` at arrival are dropped.
//!
//! `--from RUN_DIR/recording.mcap` prints the topic's messages from a SITL
//! recording instead (in reception order, same formats), so that a run can
//! be inspected with the same command and piped into any JSON tool.

use anyhow::{Result, anyhow};
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::io::Write;
use std::time::Duration;

use crate::live::tap;

/// Arguments of `uam echo`.
#[derive(clap::Args, Debug)]
pub struct EchoArgs {
    /// Topic name, e.g. `state` or `health/planner`.
    pub topic: String,
    /// One JSON object per line.
    #[arg(long)]
    pub json: bool,
    /// IPC prefix of the stack.
    #[arg(long, value_name = "P", env = "UAM_IPC_PREFIX", default_value = "")]
    pub ipc_prefix: String,
    /// Stop after this many messages.
    #[arg(long, value_name = "N")]
    pub count: Option<u64>,
    /// Read the topic from a recording (`recording.mcap` of a run folder, or
    /// the run folder itself) instead of the live stack.
    #[arg(long, value_name = "FILE")]
    pub from: Option<std::path::PathBuf>,
    /// Over Zenoh instead of shared memory (TOPIC is then VEHICLE/TOPIC).
    #[cfg(feature = "zenoh")]
    #[command(flatten)]
    pub ground: crate::live::zenoh::GroundArgs,
}

/// Prints the topic's messages from a recording.
fn run_from(a: &EchoArgs, path: &std::path::Path) -> Result<()> {
    let file = if path.is_dir() {
        path.join("recording.mcap")
    } else {
        path.to_path_buf()
    };
    let limit = a.count.unwrap_or(u64::MAX);
    let mut printed = 0u64;
    let mut out = std::io::stdout().lock();
    let found = uam_record::mcap::for_each_json(&file, &a.topic, |mut m| {
        if printed >= limit {
            return false;
        }
        if m.topic.starts_with("health/") {
            name_counters(&mut m.value);
        }
        let line = if a.json {
            m.value.to_string()
        } else {
            format!(
                "--- {} seq {} stamp_ns {}\n{}",
                m.topic,
                m.sequence,
                m.publish_time,
                serde_json::to_string_pretty(&m.value).unwrap_or_default()
            )
        };
        printed += 1;
        writeln!(out, "{line}").is_ok()
    })?;
    if !found {
        return Err(anyhow!(
            "{}: no topic `{}` recorded",
            file.display(),
            a.topic
        ));
    }
    Ok(())
}

/// Adds `counters_named` (`{"outliers": 3, ...}`) to a `Health` message's
/// JSON when its `node_id` names a service with named counters.
pub fn name_counters(v: &mut serde_json::Value) {
    let Some(names) = v["node_id"]
        .as_u64()
        .and_then(uam_msgs::NodeId::from_u64)
        .and_then(uam_msgs::counters::names)
    else {
        return;
    };
    let Some(values) = v["counters"].as_array() else {
        return;
    };
    let named: serde_json::Map<String, serde_json::Value> = names
        .iter()
        .zip(values)
        .filter(|(n, _)| !n.is_empty())
        .map(|(n, x)| (n.to_string(), x.clone()))
        .collect();
    v["counters_named"] = serde_json::Value::Object(named);
}

/// Formats one message for `uam echo`.
pub fn format_message(topic: &str, msg: &dyn tap::Erased, meta: &tap::Meta, json: bool) -> String {
    let mut v = msg.to_json();
    if topic.starts_with("health/") {
        name_counters(&mut v);
    }
    if json {
        v.to_string()
    } else {
        format!(
            "--- {topic} seq {} stamp_ns {}\n{}",
            meta.seq,
            meta.stamp_ns,
            serde_json::to_string_pretty(&v).unwrap_or_default()
        )
    }
}

/// Runs `uam echo`.
pub fn run(a: EchoArgs) -> Result<()> {
    if let Some(path) = &a.from {
        return run_from(&a, path);
    }
    #[cfg(feature = "zenoh")]
    if let Some(endpoint) = &a.ground.zenoh {
        return crate::live::zenoh::echo(&a.ground, endpoint, &a.topic, a.json, a.count);
    }
    let ipc = tap::tool_node("echo", &a.ipc_prefix)?;
    let t = tap::open(&ipc, &a.topic)?;
    let ws = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("create waitset: {e:?}"))?;
    let _wake = ws
        .attach_notification(t.listener())
        .map_err(|e| anyhow!("attach listener: {e:?}"))?;
    let _poll = ws
        .attach_interval(Duration::from_millis(50))
        .map_err(|e| anyhow!("attach interval: {e:?}"))?;
    let limit = a.count.unwrap_or(u64::MAX);
    let mut printed = 0u64;
    let mut out = std::io::stdout().lock();
    let mut closed = false;
    while printed < limit && !closed {
        match ws.wait_and_process_once(|_| CallbackProgression::Continue) {
            Ok(WaitSetRunResult::TerminationRequest) => break,
            Ok(_) => {}
            Err(e) => return Err(anyhow!("wait: {e:?}")),
        }
        t.drain(&mut |m, meta| {
            if printed >= limit || closed {
                return;
            }
            let line = format_message(t.topic(), m, &meta, a.json);
            if writeln!(out, "{line}").and_then(|_| out.flush()).is_err() {
                closed = true;
            }
            printed += 1;
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_health_message_gets_its_counters_by_the_services_names() {
        let mut v = serde_json::json!({
            "node_id": uam_msgs::NodeId::Estimator as u64,
            "counters": [3, 0, 0, 0, 0, 0, 1, 9],
        });
        name_counters(&mut v);
        assert_eq!(v["counters_named"]["outliers"], 3);
        assert_eq!(v["counters_named"]["resets"], 1);
        assert_eq!(v["counters_named"]["no_clock"], 9);
    }

    #[test]
    fn a_tools_health_is_left_as_it_is() {
        let mut v = serde_json::json!({
            "node_id": uam_msgs::NodeId::Tool as u64,
            "counters": [1, 2, 3, 4, 5, 6, 7, 8],
        });
        name_counters(&mut v);
        assert!(v.get("counters_named").is_none(), "{v}");
    }
}
