//! The flight recorder of the UAM flight stack: every topic (or a chosen
//! subset) into streaming MCAP files while the stack runs.
//!
//! - [`taps`]: a subscriber per topic, each message turned into JSON with
//!   its channel's JSON Schema ([`Item`]).
//! - [`writer`]: a thread that owns the file, fed through a bounded queue,
//!   so that a slow disk never slows the IPC side (a full queue drops and
//!   counts, per topic).
//! - [`recorder`]: the files: chunked and compressed, each chunk on disk
//!   (`fdatasync`) at most `recorder.chunk_ms` after its first message, so
//!   that a SIGKILL or a power cut loses at most that; split by size and
//!   age; the oldest deleted beyond `recorder.budget_mb`; stopped while the
//!   disk has less than `recorder.min_free_mb` free.
//! - [`view`]: Foxglove's well-known-schema channels (`/tf`, `/scene`, ...)
//!   in the same file, built in the writer thread ([`uam_foxglove`]).
//! - [`recover`]: reading a file that was never closed, and rewriting it
//!   whole (`uam record --recover`).
//!
//! In every file: `log_time` is UTC (ns since the Unix epoch), the message
//! `publish_time` its `header.stamp_ns` (the stack's clock: monotonic on
//! the vehicle, sim time in SITL), metadata `uam.run` (run id, host,
//! version, the monotonic-to-UTC mapping), one record per configuration
//! file, and at close `uam.recorder` with each topic's counts
//! ([`TopicStats`]).
//!
//! `uam-recorder` (a systemd unit) and `uam record` are the same code
//! ([`service::run`]); `uam sitl` records through [`taps`] and [`writer`]
//! too.

pub mod file;
pub mod recorder;
pub mod recover;
pub mod service;
pub mod taps;
pub mod view;
pub mod writer;

pub use file::{ChannelSpec, McapFile};
pub use recorder::{
    ClockMap, Item, Recorder, RecorderStats, RunMeta, Settings, Stopped, Target, TopicStats,
};

use std::path::{Path, PathBuf};

/// What can go wrong while recording.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// A file-system call failed.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The error (in the message: not a separate source, so that a
        /// chain of causes does not say it twice).
        error: std::io::Error,
    },
    /// The MCAP writer or reader failed.
    #[error("{}: {error}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The error (in the message, as for `Io`).
        error: mcap::McapError,
    },
    /// A configured topic is none of the stack's.
    #[error("recorder.topics: `{0}` is no topic of the stack (see `uam top`)")]
    UnknownTopic(String),
    /// The IPC side failed.
    #[error(transparent)]
    Runtime(#[from] uam_runtime::RuntimeError),
}

impl RecorderError {
    fn mcap(path: &Path, error: mcap::McapError) -> Self {
        RecorderError::Mcap {
            path: path.to_path_buf(),
            error,
        }
    }
}
