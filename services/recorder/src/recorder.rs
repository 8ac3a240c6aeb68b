//! The recorder proper: messages in, MCAP files out, split by size and
//! age, within a disk budget, and stopped (never blocking) on a full disk.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use uam_config::RecorderCompression;

use crate::RecorderError;
use crate::file::{ChannelSpec, McapFile};

/// One message for the recorder, already JSON.
#[derive(Debug, Clone)]
pub struct Item {
    /// Its channel.
    pub channel: Arc<ChannelSpec>,
    /// `CLOCK_MONOTONIC` at reception, ns.
    pub recv_ns: u64,
    /// Which publisher sent it (sequence numbers count per publisher).
    pub publisher: u64,
    /// `header.seq` (0 for messages without a header).
    pub seq: u64,
    /// `header.stamp_ns`, the stack's clock (the sim clock in SITL), ns.
    pub stamp_ns: u64,
    /// The message as JSON.
    pub json: Vec<u8>,
    /// Whether `seq` counts this channel's messages (gaps are losses).
    pub counted: bool,
}

/// Where the recordings go.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// One file, never split (`uam sitl`'s `recording.mcap`).
    File(PathBuf),
    /// Files `<prefix>-<UTC>.mcap` in a folder, split by size and age, the
    /// oldest deleted beyond the budget.
    Folder {
        /// The folder.
        dir: PathBuf,
        /// File name prefix.
        prefix: String,
        /// Next file at this size, bytes.
        split_bytes: u64,
        /// ... or at this age, ns.
        split_ns: u64,
        /// All `<prefix>-*.mcap` files of `dir` together, bytes.
        budget_bytes: u64,
    },
}

/// How the recorder writes.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Where.
    pub target: Target,
    /// Chunk compression.
    pub compression: RecorderCompression,
    /// A chunk goes to disk at least this often, ns.
    pub chunk_ns: u64,
    /// ... or at this uncompressed size, bytes.
    pub chunk_bytes: u64,
    /// Recording stops below this much free space, bytes.
    pub min_free_bytes: u64,
}

impl Settings {
    /// The settings of an airframe's `[recorder]` table.
    pub fn from_airframe(r: &uam_config::Recorder) -> Self {
        let mb = |v: f64| (v * 1e6) as u64;
        Settings {
            target: Target::Folder {
                dir: PathBuf::from(&r.dir),
                prefix: "uam".into(),
                split_bytes: mb(r.split_mb),
                split_ns: (r.split_s * 1e9) as u64,
                budget_bytes: mb(r.budget_mb),
            },
            compression: r.compression,
            chunk_ns: (r.chunk_ms * 1e6) as u64,
            chunk_bytes: 4 << 20,
            min_free_bytes: mb(r.min_free_mb),
        }
    }
}

/// Counts of one topic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct TopicStats {
    /// Messages written.
    pub written: u64,
    /// Messages the publisher sent that never reached the recorder (gaps in
    /// `header.seq`).
    pub lost: u64,
    /// Messages dropped because the writer fell behind.
    pub dropped_behind: u64,
    /// Messages not written because recording was stopped (disk).
    pub dropped_disk: u64,
}

/// Why the recorder is not recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Stopped {
    /// Free space fell under `min_free_bytes`.
    DiskFull {
        /// Free bytes seen.
        free: u64,
    },
    /// A write failed.
    Error(String),
}

/// The recorder's state, for health.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecorderStats {
    /// Per topic.
    pub topics: BTreeMap<String, TopicStats>,
    /// Files started.
    pub files: u64,
    /// The file being written.
    pub current: Option<PathBuf>,
    /// Bytes on disk in the current file.
    pub bytes: u64,
    /// Files deleted to keep the budget.
    pub deleted: u64,
    /// Chunks put on disk.
    pub chunks: u64,
    /// Set while not recording.
    pub stopped: Option<Stopped>,
}

impl RecorderStats {
    /// Messages written, all topics.
    pub fn written(&self) -> u64 {
        self.topics.values().map(|t| t.written).sum()
    }
    /// Messages lost or dropped, all topics and reasons.
    pub fn missing(&self) -> u64 {
        self.topics
            .values()
            .map(|t| t.lost + t.dropped_behind + t.dropped_disk)
            .sum()
    }
}

/// Run metadata written at the start of every file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunMeta {
    /// `uam.run`: run id, mode, project version, git commit, host, ...
    pub run: BTreeMap<String, String>,
    /// Further records by name (e.g. `uam.airframe` with the file's text).
    pub records: BTreeMap<String, BTreeMap<String, String>>,
}

/// The mapping of `CLOCK_MONOTONIC` to UTC, taken once at start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockMap {
    /// Monotonic time, ns.
    pub mono_ns: u64,
    /// UTC at the same instant, ns since the Unix epoch.
    pub utc_ns: u64,
}

impl ClockMap {
    /// The mapping now.
    pub fn now() -> Self {
        let mono_ns = uam_runtime::mono_ns();
        let utc_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        ClockMap { mono_ns, utc_ns }
    }

    /// UTC of monotonic time `mono_ns`.
    pub fn utc(&self, mono_ns: u64) -> u64 {
        (self.utc_ns as i128 + mono_ns as i128 - self.mono_ns as i128).max(0) as u64
    }
}

/// Writes [`Item`]s into MCAP files.
pub struct Recorder {
    settings: Settings,
    meta: RunMeta,
    clock: ClockMap,
    file: Option<McapFile>,
    file_started_ns: u64,
    stats: RecorderStats,
    last_seq: BTreeMap<(String, u64), u64>,
    /// When free space was last checked, ns.
    free_checked_ns: Option<u64>,
}

/// How often free space is checked while recording, ns.
const FREE_CHECK_NS: u64 = 1_000_000_000;

/// Free bytes for unprivileged users on the file system of `dir`.
pub fn free_bytes(dir: &Path) -> Option<u64> {
    let s = nix::sys::statvfs::statvfs(dir).ok()?;
    Some(s.blocks_available() as u64 * s.fragment_size() as u64)
}

impl Recorder {
    /// A recorder; nothing is created on disk until the first message.
    pub fn new(settings: Settings, meta: RunMeta, clock: ClockMap) -> Self {
        Recorder {
            settings,
            meta,
            clock,
            file: None,
            file_started_ns: 0,
            stats: RecorderStats::default(),
            last_seq: BTreeMap::new(),
            free_checked_ns: None,
        }
    }

    /// The counts so far.
    pub fn stats(&self) -> &RecorderStats {
        &self.stats
    }

    /// The clock mapping in use.
    pub fn clock(&self) -> ClockMap {
        self.clock
    }

    /// Counts `n` messages that were dropped before reaching the recorder (its
    /// queue was full).
    pub fn dropped_behind(&mut self, topic: &str, n: u64) {
        self.topic(topic).dropped_behind += n;
    }

    fn topic(&mut self, topic: &str) -> &mut TopicStats {
        if !self.stats.topics.contains_key(topic) {
            self.stats
                .topics
                .insert(topic.to_string(), TopicStats::default());
        }
        self.stats.topics.get_mut(topic).expect("inserted")
    }

    fn dir(&self) -> PathBuf {
        match &self.settings.target {
            Target::File(p) => p
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
            Target::Folder { dir, .. } => dir.clone(),
        }
    }

    /// Checks the disk at most once a second; stops or resumes recording.
    fn check_disk(&mut self, now_ns: u64) {
        if self
            .free_checked_ns
            .is_some_and(|t| now_ns.saturating_sub(t) < FREE_CHECK_NS)
        {
            return;
        }
        self.free_checked_ns = Some(now_ns);
        let Some(free) = free_bytes(&self.dir()) else {
            return;
        };
        let full = free < self.settings.min_free_bytes;
        match (&self.stats.stopped, full) {
            (None, true) => {
                tracing::error!(
                    "recording stopped: {free} bytes free in {}, under recorder.min_free_mb",
                    self.dir().display()
                );
                self.close_file();
                self.stats.stopped = Some(Stopped::DiskFull { free });
            }
            (Some(Stopped::DiskFull { .. }), false) => {
                tracing::info!("recording again: {free} bytes free");
                self.stats.stopped = None;
            }
            _ => {}
        }
    }

    /// Records `item` at monotonic time `now_ns`.
    pub fn record(&mut self, item: &Item, now_ns: u64) {
        let topic = item.channel.topic.as_str();
        if item.counted {
            let last = self
                .last_seq
                .insert((topic.to_string(), item.publisher), item.seq);
            // A seq that goes back is a restarted publisher, not a loss.
            if let Some(l) = last
                && item.seq > l + 1
            {
                self.topic(topic).lost += item.seq - l - 1;
            }
        }
        self.check_disk(now_ns);
        if self.stats.stopped.is_some() {
            self.topic(topic).dropped_disk += 1;
            return;
        }
        if let Err(e) = self.write(item, now_ns) {
            tracing::error!("recording stopped: {e}");
            self.file = None;
            self.stats.current = None;
            self.stats.stopped = Some(Stopped::Error(e.to_string()));
            self.topic(topic).dropped_disk += 1;
        }
    }

    fn write(&mut self, item: &Item, now_ns: u64) -> Result<(), RecorderError> {
        self.rotate_if_due(now_ns)?;
        if self.file.is_none() {
            self.open(now_ns)?;
        }
        let utc = self.clock.utc(item.recv_ns);
        let f = self.file.as_mut().expect("opened");
        let id = f.channel(&item.channel)?;
        f.write(id, item.seq as u32, utc, item.stamp_ns, &item.json, now_ns)?;
        self.topic(&item.channel.topic).written += 1;
        Ok(())
    }

    fn rotate_if_due(&mut self, now_ns: u64) -> Result<(), RecorderError> {
        let Target::Folder {
            split_bytes,
            split_ns,
            ..
        } = self.settings.target
        else {
            return Ok(());
        };
        let Some(f) = &self.file else { return Ok(()) };
        if f.len() >= split_bytes || now_ns.saturating_sub(self.file_started_ns) >= split_ns {
            self.finish_file()?;
        }
        Ok(())
    }

    fn open(&mut self, now_ns: u64) -> Result<(), RecorderError> {
        let path = match self.settings.target.clone() {
            Target::File(p) => {
                if self.stats.files > 0 {
                    // One file only: a second open would overwrite the first.
                    return Err(RecorderError::Io {
                        path: p.clone(),
                        error: std::io::Error::other("the recording file was already closed"),
                    });
                }
                p
            }
            Target::Folder { dir, prefix, .. } => {
                std::fs::create_dir_all(&dir).map_err(|e| RecorderError::Io {
                    path: dir.clone(),
                    error: e,
                })?;
                self.keep_budget()?;
                next_file_name(&dir, &prefix, self.clock.utc(now_ns))
            }
        };
        let mut f = McapFile::create(&path, self.settings.compression, self.settings.chunk_bytes)?;
        let mut run = self.meta.run.clone();
        run.insert("file_index".into(), self.stats.files.to_string());
        run.insert("clock_monotonic_ns".into(), self.clock.mono_ns.to_string());
        run.insert("clock_utc_ns".into(), self.clock.utc_ns.to_string());
        f.metadata("uam.run", run)?;
        for (name, values) in &self.meta.records {
            f.metadata(name, values.clone())?;
        }
        tracing::info!("recording to {}", path.display());
        self.stats.files += 1;
        self.stats.current = Some(path);
        self.file = Some(f);
        self.file_started_ns = now_ns;
        Ok(())
    }

    /// Deletes the oldest recordings of the folder while, with a file of
    /// `split_bytes` more, they would exceed the budget.
    fn keep_budget(&mut self) -> Result<(), RecorderError> {
        let Target::Folder {
            dir,
            prefix,
            split_bytes,
            budget_bytes,
            ..
        } = &self.settings.target
        else {
            return Ok(());
        };
        let mut files = recordings_in(dir, prefix);
        let mut total: u64 = files.iter().map(|(_, n)| n).sum();
        files.sort();
        for (path, len) in files {
            if total + split_bytes <= *budget_bytes {
                break;
            }
            match std::fs::remove_file(&path) {
                Ok(()) => {
                    tracing::info!("deleted {} to keep recorder.budget_mb", path.display());
                    total -= len;
                    self.stats.deleted += 1;
                }
                Err(e) => tracing::warn!("cannot delete {}: {e}", path.display()),
            }
        }
        Ok(())
    }

    /// Puts the open chunk on disk when it is old enough; call often.
    pub fn tick(&mut self, now_ns: u64) {
        self.check_disk(now_ns);
        let chunk_ns = self.settings.chunk_ns;
        let Some(f) = &mut self.file else { return };
        match f.flush_if_due(now_ns, chunk_ns) {
            Ok(true) => {
                self.stats.chunks += 1;
                self.stats.bytes = f.len();
            }
            Ok(false) => {}
            Err(e) => {
                tracing::error!("recording stopped: {e}");
                self.file = None;
                self.stats.current = None;
                self.stats.stopped = Some(Stopped::Error(e.to_string()));
            }
        }
    }

    fn losses_record(&self) -> BTreeMap<String, String> {
        self.stats
            .topics
            .iter()
            .map(|(t, s)| {
                (
                    t.clone(),
                    serde_json::to_string(s).unwrap_or_else(|_| "{}".into()),
                )
            })
            .collect()
    }

    fn finish_file(&mut self) -> Result<(), RecorderError> {
        if let Some(mut f) = self.file.take() {
            f.metadata("uam.recorder", self.losses_record())?;
            let path = f.path().to_path_buf();
            f.finish()?;
            self.stats.current = None;
            tracing::info!("closed {}", path.display());
        }
        Ok(())
    }

    fn close_file(&mut self) {
        if let Err(e) = self.finish_file() {
            tracing::error!("{e}");
        }
    }

    /// Writes the per-topic counts and the summary and closes the file.
    pub fn close(mut self) -> Result<RecorderStats, RecorderError> {
        self.finish_file()?;
        Ok(self.stats)
    }
}

/// `dir/<prefix>-<UTC>.mcap`, with `-2`, `-3`, ... when it exists.
fn next_file_name(dir: &Path, prefix: &str, utc_ns: u64) -> PathBuf {
    let t = std::time::UNIX_EPOCH + std::time::Duration::from_nanos(utc_ns);
    let stamp = humantime::format_rfc3339_seconds(t)
        .to_string()
        .replace(':', "-");
    let mut path = dir.join(format!("{prefix}-{stamp}.mcap"));
    let mut n = 2;
    while path.exists() {
        path = dir.join(format!("{prefix}-{stamp}-{n}.mcap"));
        n += 1;
    }
    path
}

/// The recordings `<prefix>-*.mcap` of `dir` and their sizes.
pub fn recordings_in(dir: &Path, prefix: &str) -> Vec<(PathBuf, u64)> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    rd.filter_map(Result::ok)
        .filter(|e| {
            let n = e.file_name();
            let n = n.to_string_lossy();
            n.starts_with(&format!("{prefix}-")) && n.ends_with(".mcap")
        })
        .filter_map(|e| Some((e.path(), e.metadata().ok()?.len())))
        .collect()
}
