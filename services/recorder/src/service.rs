//! The recorder as a process: `uam-recorder` (the unit) and `uam record`.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use uam_config::Airframe;
use uam_msgs::{NodeId, ServiceState, counters};
use uam_runtime::{CommonArgs, Event, Flow, Input, Runtime, Timer};

use crate::writer::Writer;
use crate::{ClockMap, RecorderError, RecorderStats, RunMeta, Settings, Stopped, Target};

/// What the command line changes in the airframe's `[recorder]` table.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// Record into this folder instead of `recorder.dir`.
    pub dir: Option<PathBuf>,
    /// Record into this one file (never split).
    pub file: Option<PathBuf>,
    /// Stop after this long, s.
    pub duration_s: Option<f64>,
    /// Print progress once a second.
    pub progress: bool,
}

/// The host's name, for the run metadata.
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

/// The run metadata of a recording made with `airframe`.
pub fn run_meta(airframe: &Airframe, role: &str) -> RunMeta {
    let clock = ClockMap::now();
    let mut run = BTreeMap::new();
    run.insert(
        "run_id".into(),
        format!("{:x}-{:x}", clock.utc_ns / 1_000_000, std::process::id()),
    );
    run.insert("recorder".into(), role.to_string());
    run.insert("airframe".into(), airframe.name.clone());
    run.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    run.insert(
        "git_commit".into(),
        option_env!("UAM_GIT_COMMIT").unwrap_or("unknown").into(),
    );
    run.insert("host".into(), host_name());
    let mut records = BTreeMap::new();
    if let Ok(text) = toml::to_string(airframe) {
        records.insert(
            "uam.airframe".to_string(),
            BTreeMap::from([("toml".to_string(), text)]),
        );
    }
    RunMeta { run, records }
}

/// The health of a recorder with `stats`.
fn health(stats: &RecorderStats, behind: u64) -> (ServiceState, String, [u64; 8]) {
    let c = counters::Recorder {
        written: stats.written(),
        missing: stats.missing().max(behind),
        files: stats.files,
        bytes: stats.bytes,
        chunks: stats.chunks,
        deleted: stats.deleted,
        stopped: stats.stopped.is_some() as u64,
    };
    let (state, detail) = match &stats.stopped {
        Some(Stopped::DiskFull { free }) => (
            ServiceState::Degraded,
            format!(
                "not recording: disk full ({:.0} MB free)",
                *free as f64 / 1e6
            ),
        ),
        Some(Stopped::Error(e)) => (ServiceState::Error, format!("not recording: {e}")),
        None => (
            ServiceState::Ok,
            match &stats.current {
                Some(p) => format!(
                    "{} msgs, {} missing, {}",
                    c.written,
                    c.missing,
                    p.file_name()
                        .map_or_else(String::new, |n| n.to_string_lossy().into())
                ),
                None => "waiting for messages".into(),
            },
        ),
    };
    (state, detail, c.to_slots())
}

/// Drains `tap` into `writer`.
fn drain(tap: &dyn crate::taps::Tap, writer: &mut Writer) {
    crate::taps::drain(tap, writer, &mut |_, _| {});
}

/// Records the stack with IPC prefix `common.ipc_prefix` until SIGTERM,
/// SIGINT or the duration; returns the counts.
pub fn run(common: &CommonArgs, o: &Overrides) -> anyhow::Result<RecorderStats> {
    let airframe = common.load_airframe()?;
    let mut settings = Settings::from_airframe(&airframe.recorder);
    if let Some(d) = &o.dir
        && let Target::Folder { dir, .. } = &mut settings.target
    {
        *dir = d.clone();
    }
    if let Some(f) = &o.file {
        settings.target = Target::File(f.clone());
    }
    let names = crate::taps::select(&airframe.recorder.topics)?;
    let mut rt = Runtime::new("recorder", NodeId::Recorder, common, &airframe)?;
    let taps = crate::taps::taps(rt.ipc(), &names)?;
    let meta = run_meta(&airframe, "uam-recorder");
    let clock = ClockMap::now();
    let view = crate::view::View::new(&airframe, clock, None);
    let mut writer = Writer::spawn(settings.clone(), meta, clock, Some(view)).map_err(|e| {
        RecorderError::Io {
            path: "recorder-write".into(),
            error: e,
        }
    })?;
    let where_to = match &settings.target {
        Target::File(p) => p.display().to_string(),
        Target::Folder { dir, .. } => dir.display().to_string(),
    };
    tracing::info!("recording {} topics to {where_to}", taps.len());
    if o.progress {
        println!(
            "uam record: {} topics to {where_to}; Ctrl-C stops",
            taps.len()
        );
    }
    let waited: Vec<usize> = (0..taps.len())
        .filter(|&i| taps[i].input().is_some())
        .collect();
    let inputs: Vec<&dyn Input> = waited.iter().filter_map(|&i| taps[i].input()).collect();
    let sampled: Vec<usize> = (0..taps.len())
        .filter(|&i| taps[i].input().is_none())
        .collect();
    let mut timers = [
        Timer::hz(100.0),
        Timer::hz(airframe.rates.health_hz),
        Timer::hz(1.0),
    ];
    let start = std::time::Instant::now();
    let deadline = o.duration_s.map(Duration::from_secs_f64);
    let (state, detail, slots) = health(&writer.stats(), 0);
    rt.ctx().health.state = Some(state);
    rt.ctx().health.detail = detail;
    rt.ctx().health.counters = slots;
    let result = rt.run(&inputs, &mut timers, |ctx, ev| {
        match ev {
            Event::Input(k) => drain(taps[waited[k]].as_ref(), &mut writer),
            Event::Timer(0) => {
                for &i in &sampled {
                    drain(taps[i].as_ref(), &mut writer);
                }
            }
            Event::Timer(1) => {
                let behind = writer.dropped_behind();
                let (state, detail, slots) = health(&writer.stats(), behind);
                ctx.health.state = Some(state);
                ctx.health.detail = detail;
                ctx.health.counters = slots;
                ctx.health.messages_out = slots[0];
                if writer.is_finished() {
                    return Flow::Stop;
                }
            }
            Event::Timer(_) => {
                if o.progress {
                    let s = writer.stats();
                    println!(
                        "uam record: {} msgs, {} missing, {:.1} MB in {}",
                        s.written(),
                        s.missing().max(writer.dropped_behind()),
                        s.bytes as f64 / 1e6,
                        s.current
                            .as_ref()
                            .map_or_else(|| "-".into(), |p| p.display().to_string())
                    );
                }
            }
        }
        if deadline.is_some_and(|d| start.elapsed() >= d) {
            return Flow::Stop;
        }
        Flow::Continue
    });
    // What is still in flight.
    for t in &taps {
        drain(t.as_ref(), &mut writer);
    }
    let stats = writer.close()?;
    result?;
    tracing::info!(
        "recorder stopping: {} msgs written, {} missing, {} files",
        stats.written(),
        stats.missing(),
        stats.files
    );
    Ok(stats)
}
