//! One MCAP file being written: chunked, compressed, each chunk on disk
//! (`fdatasync`) once it closes, so that a crash loses at most the open one.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use uam_config::RecorderCompression;

use crate::RecorderError;

/// What a channel carries: its topic and the schema of its messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Topic, e.g. `state` or `/tf`.
    pub topic: String,
    /// Schema name, e.g. `uam::UamState` or `foxglove.FrameTransforms`.
    pub schema_name: String,
    /// JSON Schema text.
    pub schema: Vec<u8>,
}

/// The file under the MCAP writer: a buffered file that counts the bytes it
/// holds and makes them durable when the writer flushes (after a chunk).
struct DurableFile {
    inner: BufWriter<File>,
    len: Arc<AtomicU64>,
}

impl Write for DurableFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        // The MCAP writer seeks back only to fill in lengths it already
        // wrote: the length is the furthest position reached.
        let pos = self.inner.stream_position()?;
        self.len.fetch_max(pos, Ordering::Relaxed);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()?;
        self.inner.get_ref().sync_data()
    }
}

impl Seek for DurableFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

/// An MCAP file open for writing.
pub struct McapFile {
    path: PathBuf,
    writer: mcap::Writer<DurableFile>,
    channels: BTreeMap<String, u16>,
    len: Arc<AtomicU64>,
    messages: u64,
    /// When the open chunk got its first message (caller's clock), ns.
    chunk_since_ns: Option<u64>,
}

impl McapFile {
    /// Creates `path` (it must not exist) with chunks of at most
    /// `chunk_bytes` uncompressed.
    pub fn create(
        path: &Path,
        compression: RecorderCompression,
        chunk_bytes: u64,
    ) -> Result<Self, RecorderError> {
        let io = |e: std::io::Error| RecorderError::Io {
            path: path.to_path_buf(),
            error: e,
        };
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(io)?;
        let compression = match compression {
            RecorderCompression::Zstd => Some(mcap::Compression::Zstd),
            RecorderCompression::Lz4 => Some(mcap::Compression::Lz4),
            RecorderCompression::None => None,
        };
        let len = Arc::new(AtomicU64::new(0));
        let writer = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("uam-recorder ", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .chunk_size(Some(chunk_bytes))
            .create(DurableFile {
                inner: BufWriter::with_capacity(1 << 16, file),
                len: Arc::clone(&len),
            })
            .map_err(|e| RecorderError::mcap(path, e))?;
        Ok(McapFile {
            path: path.to_path_buf(),
            writer,
            channels: BTreeMap::new(),
            len,
            messages: 0,
            chunk_since_ns: None,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Bytes written to the file so far (the open chunk is not counted).
    pub fn len(&self) -> u64 {
        self.len.load(Ordering::Relaxed)
    }

    /// True before anything reached the file.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// The channel id of `spec.topic`, added (with its schema) the first
    /// time.
    pub fn channel(&mut self, spec: &ChannelSpec) -> Result<u16, RecorderError> {
        if let Some(&id) = self.channels.get(&spec.topic) {
            return Ok(id);
        }
        let schema = self
            .writer
            .add_schema(&spec.schema_name, "jsonschema", &spec.schema)
            .map_err(|e| RecorderError::mcap(&self.path, e))?;
        let id = self
            .writer
            .add_channel(schema, &spec.topic, "json", &BTreeMap::new())
            .map_err(|e| RecorderError::mcap(&self.path, e))?;
        self.channels.insert(spec.topic.clone(), id);
        Ok(id)
    }

    /// Writes one JSON message on channel `id`. `log_time` and
    /// `publish_time` are ns since the Unix epoch; `now_ns` (any clock)
    /// starts the chunk's age.
    pub fn write(
        &mut self,
        id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        json: &[u8],
        now_ns: u64,
    ) -> Result<(), RecorderError> {
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence,
            log_time,
            publish_time,
        };
        self.writer
            .write_to_known_channel(&header, json)
            .map_err(|e| RecorderError::mcap(&self.path, e))?;
        self.messages += 1;
        self.chunk_since_ns.get_or_insert(now_ns);
        Ok(())
    }

    /// Writes a metadata record.
    pub fn metadata(
        &mut self,
        name: &str,
        values: BTreeMap<String, String>,
    ) -> Result<(), RecorderError> {
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: name.to_string(),
                metadata: values,
            })
            .map_err(|e| RecorderError::mcap(&self.path, e))
    }

    /// Closes the open chunk and puts it on disk when it is `max_age_ns`
    /// old or more at `now_ns`; returns whether it did.
    pub fn flush_if_due(&mut self, now_ns: u64, max_age_ns: u64) -> Result<bool, RecorderError> {
        match self.chunk_since_ns {
            Some(t) if now_ns.saturating_sub(t) >= max_age_ns => {
                self.flush()?;
                Ok(true)
            }
            _ => Ok(false),
        }
    }

    /// Closes the open chunk and puts the file on disk.
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        self.chunk_since_ns = None;
        self.writer
            .flush()
            .map_err(|e| RecorderError::mcap(&self.path, e))
    }

    /// Writes the summary (indexes, statistics) and the footer.
    pub fn finish(mut self) -> Result<(), RecorderError> {
        self.writer
            .finish()
            .map_err(|e| RecorderError::mcap(&self.path, e))?;
        let mut sink = self.writer.into_inner();
        sink.flush().map_err(|e| RecorderError::Io {
            path: self.path.clone(),
            error: e,
        })
    }
}
