//! Reading a recording that was never closed (the recorder was killed, or
//! the power went), and rewriting it as a whole file.
//!
//! Every chunk the recorder closed is complete on disk; what follows the
//! last one (a chunk being written) is cut off. The tolerant reader reads
//! up to there and says where it stopped.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use mcap::read::Options;

use crate::RecorderError;
use crate::file::{ChannelSpec, McapFile};

/// One message read back.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadMessage {
    /// Its channel.
    pub channel: Arc<ChannelSpec>,
    /// MCAP sequence.
    pub sequence: u32,
    /// `log_time`, ns.
    pub log_time: u64,
    /// `publish_time`, ns.
    pub publish_time: u64,
    /// The message bytes (JSON).
    pub data: Vec<u8>,
}

/// What a tolerant read found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recovered {
    /// Every complete message, in file order.
    pub messages: Vec<ReadMessage>,
    /// Metadata records, in file order.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Whether the file ended properly (footer and magic).
    pub complete: bool,
    /// Why reading stopped early, if it did.
    pub cut: Option<String>,
}

/// Reads `path` up to its first damaged or missing record.
pub fn read_tolerant(path: &Path) -> Result<Recovered, RecorderError> {
    let bytes = std::fs::read(path).map_err(|e| RecorderError::Io {
        path: path.to_path_buf(),
        error: e,
    })?;
    let mut out = Recovered::default();
    let stream = mcap::MessageStream::new_with_options(&bytes, Options::IgnoreEndMagic.into())
        .map_err(|e| RecorderError::mcap(path, e))?;
    let mut channels: BTreeMap<u16, Arc<ChannelSpec>> = BTreeMap::new();
    for m in stream {
        match m {
            Ok(m) => {
                let spec = channels
                    .entry(m.channel.id)
                    .or_insert_with(|| {
                        Arc::new(ChannelSpec {
                            topic: m.channel.topic.clone(),
                            schema_name: m
                                .channel
                                .schema
                                .as_ref()
                                .map_or_else(String::new, |s| s.name.clone()),
                            schema: m
                                .channel
                                .schema
                                .as_ref()
                                .map_or_else(Vec::new, |s| s.data.to_vec()),
                        })
                    })
                    .clone();
                out.messages.push(ReadMessage {
                    channel: spec,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                    data: m.data.to_vec(),
                });
            }
            Err(e) => {
                out.cut = Some(e.to_string());
                break;
            }
        }
    }
    if let Ok(reader) =
        mcap::read::LinearReader::new_with_options(&bytes, Options::IgnoreEndMagic.into())
    {
        for r in reader {
            match r {
                Ok(mcap::records::Record::Metadata(m)) => out.metadata.push((m.name, m.metadata)),
                Ok(mcap::records::Record::Footer(_)) => out.complete = out.cut.is_none(),
                Ok(_) => {}
                Err(_) => break,
            }
        }
    }
    Ok(out)
}

/// Rewrites what [`read_tolerant`] finds in `input` as a complete file
/// `output` (summary and indexes), metadata first. Returns the messages
/// kept and where the input was cut.
pub fn recover(input: &Path, output: &Path) -> Result<(usize, Option<String>), RecorderError> {
    let r = read_tolerant(input)?;
    let mut f = McapFile::create(output, uam_config::RecorderCompression::Zstd, 4 << 20)?;
    for (name, values) in &r.metadata {
        f.metadata(name, values.clone())?;
    }
    let mut ids: BTreeMap<String, u16> = BTreeMap::new();
    for m in &r.messages {
        let id = match ids.get(&m.channel.topic) {
            Some(&id) => id,
            None => {
                let id = f.channel(&m.channel)?;
                ids.insert(m.channel.topic.clone(), id);
                id
            }
        };
        f.write(id, m.sequence, m.log_time, m.publish_time, &m.data, 0)?;
    }
    let n = r.messages.len();
    f.finish()?;
    Ok((n, r.cut))
}
