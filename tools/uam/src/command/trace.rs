//! `uam trace`: Chrome trace events (open in Perfetto or chrome://tracing)
//! of the hops of the stack's traces ([`uam_record::hops`] has the formats).
//!
//! - `uam trace export RUN_DIR [--out FILE]` reads `RUN_DIR/hops.jsonl` and
//!   writes `RUN_DIR/trace.json` (or FILE).
//! - `uam trace live --seconds N [--out FILE] [--ipc-prefix P]` subscribes
//!   to `trace/hops` for N seconds and writes FILE (default `trace.json`).

use anyhow::{Result, anyhow, bail};
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::path::{Path, PathBuf};
use std::time::Duration;
use uam_msgs::HopTrace;
use uam_record::hops::{read_hops_jsonl, write_trace};
use uam_runtime::mono_ns;

use crate::live::tap;

/// Trace commands.
#[derive(clap::Subcommand, Debug)]
pub enum TraceCommand {
    /// Convert RUN_DIR/hops.jsonl into Chrome trace events.
    Export {
        /// Run folder holding hops.jsonl.
        run_dir: PathBuf,
        /// Output file (default RUN_DIR/trace.json).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Record trace/hops of a running stack for a while.
    Live {
        /// How long to record, seconds.
        #[arg(long, value_name = "N")]
        seconds: f64,
        /// Output file.
        #[arg(long, value_name = "FILE", default_value = "trace.json")]
        out: PathBuf,
        /// IPC prefix of the stack.
        #[arg(long, value_name = "P", env = "UAM_IPC_PREFIX", default_value = "")]
        ipc_prefix: String,
    },
}

fn write_and_say(path: &Path, hops: &[HopTrace]) -> Result<()> {
    let events = write_trace(path, hops)?;
    eprintln!(
        "uam: {} traces, {events} events -> {}",
        hops.len(),
        path.display()
    );
    Ok(())
}

/// Collects `trace/hops` of the stack with prefix `prefix` for `seconds`.
pub fn record_live(prefix: &str, seconds: f64) -> Result<Vec<HopTrace>> {
    let ipc = tap::tool_node("trace", prefix)?;
    let t = tap::open(&ipc, "trace/hops")?;
    let ws = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("create waitset: {e:?}"))?;
    let _g = ws
        .attach_notification(t.listener())
        .map_err(|e| anyhow!("attach listener: {e:?}"))?;
    let end = mono_ns() + (seconds.max(0.0) * 1e9) as u64;
    let mut out = Vec::new();
    loop {
        let now = mono_ns();
        if now >= end {
            break;
        }
        let r = ws.wait_and_process_once_with_timeout(
            |_| CallbackProgression::Continue,
            Duration::from_nanos(end - now),
        );
        match r {
            Ok(WaitSetRunResult::TerminationRequest) => break,
            Ok(_) => {}
            Err(e) => return Err(anyhow!("wait: {e:?}")),
        }
        t.drain(&mut |m, _| {
            if let Some(h) = m.as_any().downcast_ref::<HopTrace>() {
                out.push(*h);
            }
        });
    }
    Ok(out)
}

/// Runs a trace command.
pub fn run(c: TraceCommand) -> Result<()> {
    match c {
        TraceCommand::Export { run_dir, out } => {
            let hops = read_hops_jsonl(&run_dir.join("hops.jsonl"))?;
            write_and_say(&out.unwrap_or_else(|| run_dir.join("trace.json")), &hops)
        }
        TraceCommand::Live {
            seconds,
            out,
            ipc_prefix,
        } => {
            if !seconds.is_finite() || seconds <= 0.0 {
                bail!("--seconds: must be a positive number, got {seconds}");
            }
            let hops = record_live(&ipc_prefix, seconds)?;
            write_and_say(&out, &hops)
        }
    }
}
