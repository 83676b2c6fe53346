//! Why a recording could not be written or read.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: MCAP: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("{path}: no `atoc` metadata record with a `world`: not an atoc recording")]
    NotAtoc { path: PathBuf },
    #[error("{path}: message on channel {channel} which no channel record declares")]
    UnknownChannel { path: PathBuf, channel: u16 },
    #[error("{path}: topic {topic}: schema {schema:?} is not an atoc message type")]
    UnknownSchema {
        path: PathBuf,
        topic: String,
        schema: String,
    },
    #[error("{path}: topic {topic}, message {index}: {reason}")]
    BadMessage {
        path: PathBuf,
        topic: String,
        index: usize,
        reason: String,
    },
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("the recording was already finished")]
    AlreadyFinished,
}
