use std::time::Duration;

use thiserror::Error;

#[derive(Debug, Error)]
pub enum BusError {
    #[error("zenoh configuration `{key}`: {reason}")]
    Config { key: String, reason: String },
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("timed out after {after:?} {what}")]
    Timeout { what: &'static str, after: Duration },
    #[error(transparent)]
    Protocol(#[from] atoc_protocol::DecodeError),
    #[error("refusing to send an invalid message: {0}")]
    Invalid(atoc_protocol::ValidationError),
}
