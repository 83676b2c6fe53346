//! Reading a recording back: every message, typed, in file order.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use atoc_protocol::{Message, MessageKind};
use mcap::records::Record;

use super::error::RecordingError;
use super::{MESSAGE_ENCODING, METADATA_NAME};
use crate::kinds;

/// A whole recording.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The world the recorder watched (`atoc` metadata).
    pub world: String,
    /// Every message, in file order (the order the recorder received them).
    pub messages: Vec<Recorded>,
}

/// One recorded message.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// The zenoh key (the channel's topic).
    pub key: String,
    /// Simulated time (ns).
    pub log_time_ns: u64,
    /// Wall time at receipt (ns since the UNIX epoch).
    pub publish_time_ns: u64,
    pub msg: Message,
}

struct Channel {
    topic: String,
    kind: MessageKind,
}

/// Reads the recording at `path`: each message decoded by its channel's schema name and
/// validated (`Message::validate`). Fails on the first message that does not decode.
pub fn read(path: &Path) -> Result<Recording, RecordingError> {
    let bytes = std::fs::read(path).map_err(|source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let p = || path.to_path_buf();
    let mcap_err = |source| RecordingError::Mcap { path: p(), source };
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut channels: HashMap<u16, Channel> = HashMap::new();
    let mut world = None;
    let mut messages = Vec::new();
    for record in mcap::read::ChunkFlattener::new(&bytes).map_err(mcap_err)? {
        match record.map_err(mcap_err)? {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                let schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                let kind = crate::kinds::kind_of_schema(&schema).ok_or_else(|| {
                    RecordingError::UnknownSchema {
                        path: p(),
                        topic: c.topic.clone(),
                        schema,
                    }
                })?;
                if c.message_encoding != MESSAGE_ENCODING {
                    return Err(bad(p(), &c.topic, 0, "message encoding is not json"));
                }
                channels.insert(
                    c.id,
                    Channel {
                        topic: c.topic,
                        kind,
                    },
                );
            }
            Record::Metadata(m) if m.name == METADATA_NAME => {
                world = m.metadata.get("world").cloned();
            }
            Record::Message { header, data } => {
                let channel =
                    channels
                        .get(&header.channel_id)
                        .ok_or(RecordingError::UnknownChannel {
                            path: p(),
                            channel: header.channel_id,
                        })?;
                let index = messages.len();
                let msg = kinds::from_json(channel.kind, &data)
                    .map_err(|e| bad(p(), &channel.topic, index, e))?;
                msg.validate()
                    .map_err(|e| bad(p(), &channel.topic, index, e))?;
                messages.push(Recorded {
                    key: channel.topic.clone(),
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    msg,
                });
            }
            _ => {}
        }
    }
    let world = world.ok_or(RecordingError::NotAtoc { path: p() })?;
    Ok(Recording { world, messages })
}

fn bad(path: PathBuf, topic: &str, index: usize, reason: impl ToString) -> RecordingError {
    RecordingError::BadMessage {
        path,
        topic: topic.to_string(),
        index,
        reason: reason.to_string(),
    }
}
