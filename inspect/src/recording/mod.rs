//! Recordings of an atoc system in MCAP (Foxglove's format), and their reader.
//!
//! The contract (what [`read`] and `atoc plot` rely on):
//! - one channel per zenoh key, topic = the full key (`atoc/default/ugv/ugv0/cmd`), message
//!   encoding [`MESSAGE_ENCODING`] (`json`);
//! - its schema: name = the message type ([`atoc_protocol::MessageKind`], e.g. `WheelCmd`),
//!   encoding [`SCHEMA_ENCODING`] (`jsonschema`), data = the type's JSON Schema;
//! - message data = the payload struct as JSON (the `WheelCmd`, not the `Message` envelope);
//! - log time = the message's `stamp_ns` (simulated time; a message without a stamp gets the
//!   last clock tick's), publish time = wall time at receipt (ns since the UNIX epoch);
//! - a metadata record [`METADATA_NAME`] (`atoc`) with `world` and `protocol_version`.
//!
//! Undecodable samples are not written, only counted.

mod error;
mod read;
mod write;

pub use error::RecordingError;
pub use read::{Recorded, Recording, read};
pub use write::{RecordCounts, RecordingWriter};

/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// Encoding of every schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// Name of the metadata record holding `world` and `protocol_version`.
pub const METADATA_NAME: &str = "atoc";
