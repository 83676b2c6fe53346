//! Writing a recording as samples arrive: a channel per key and a schema per message type,
//! added at their first message. Memory stays bounded: the MCAP writer keeps one chunk
//! (1 MiB) and the indexes.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use atoc_protocol::{Message, MessageKind, PROTOCOL_VERSION};
use serde::Serialize;

use super::error::RecordingError;
use super::{MESSAGE_ENCODING, METADATA_NAME, SCHEMA_ENCODING};
use crate::kinds::{self, PayloadJson};
use crate::sample::{Content, decode_sample};

/// What a recording holds, and what it left out.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RecordCounts {
    /// Messages written.
    pub messages: u64,
    /// Channels (keys) written.
    pub channels: usize,
    /// Samples that did not decode (not written).
    pub undecodable: u64,
    /// Messages of another type than the first one on their key (not written: a channel has
    /// one schema).
    pub wrong_type: u64,
    /// Messages written per key.
    pub per_key: BTreeMap<String, u64>,
}

struct Channel {
    id: u16,
    kind: MessageKind,
    sequence: u32,
}

/// An MCAP file being written; [`RecordingWriter::finish`] completes it (summary, footer).
pub struct RecordingWriter {
    path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    schemas: HashMap<MessageKind, u16>,
    channels: HashMap<String, Channel>,
    /// Simulated time of the latest clock tick: the log time of a message without a stamp.
    last_clock_ns: u64,
    buf: Vec<u8>,
    counts: RecordCounts,
}

impl RecordingWriter {
    /// Creates (truncates) `path` and writes the `atoc` metadata record.
    pub fn create(path: &Path, world: &str, key_expr: &str) -> Result<Self, RecordingError> {
        let file = File::create(path).map_err(|source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mcap_err = |source| RecordingError::Mcap {
            path: path.to_path_buf(),
            source,
        };
        let mut mcap = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        let metadata = BTreeMap::from([
            ("world".to_string(), world.to_string()),
            ("protocol_version".to_string(), PROTOCOL_VERSION.to_string()),
            ("key_expr".to_string(), key_expr.to_string()),
        ]);
        mcap.write_metadata(&mcap::records::Metadata {
            name: METADATA_NAME.to_string(),
            metadata,
        })
        .map_err(mcap_err)?;
        Ok(Self {
            path: path.to_path_buf(),
            mcap,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            last_clock_ns: 0,
            buf: Vec::with_capacity(1024),
            counts: RecordCounts::default(),
        })
    }

    fn mcap_err(&self, source: mcap::McapError) -> RecordingError {
        RecordingError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    /// Decodes a sample (as `atoc echo` does) and writes it; an undecodable one is counted.
    pub fn write_sample(
        &mut self,
        key: &str,
        encoding: &str,
        payload: &[u8],
        publish_time_ns: u64,
    ) -> Result<(), RecordingError> {
        match decode_sample(key, encoding, payload).content {
            Content::Message(msg) => self.write(key, &msg, publish_time_ns),
            Content::Undecodable { error, .. } => {
                tracing::debug!(key, encoding, %error, "not recorded: undecodable");
                self.counts.undecodable += 1;
                Ok(())
            }
        }
    }

    /// Writes one message on `key`'s channel (added at its first message).
    pub fn write(
        &mut self,
        key: &str,
        msg: &Message,
        publish_time_ns: u64,
    ) -> Result<(), RecordingError> {
        let log_time = msg.stamp_ns().unwrap_or(self.last_clock_ns);
        let kind = msg.kind();
        if !self.channels.contains_key(key) {
            self.add_channel(key, kind)?;
        }
        let channel = self.channels.get_mut(key).expect("added above");
        if channel.kind != kind {
            tracing::debug!(key, got = %kind, expected = %channel.kind, "not recorded: wrong type");
            self.counts.wrong_type += 1;
            return Ok(());
        }
        let header = mcap::records::MessageHeader {
            channel_id: channel.id,
            sequence: channel.sequence,
            log_time,
            publish_time: publish_time_ns,
        };
        channel.sequence = channel.sequence.wrapping_add(1);
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, &PayloadJson(msg))
            .expect("a validated message serializes to JSON");
        if let Err(e) = self.mcap.write_to_known_channel(&header, &self.buf) {
            return Err(self.mcap_err(e));
        }
        if let Message::ClockTick(t) = msg {
            self.last_clock_ns = t.stamp_ns;
        }
        self.counts.messages += 1;
        *self.counts.per_key.entry(key.to_string()).or_insert(0) += 1;
        Ok(())
    }

    fn add_channel(&mut self, key: &str, kind: MessageKind) -> Result<(), RecordingError> {
        let schema_id = match self.schemas.get(&kind) {
            Some(&id) => id,
            None => {
                let data = serde_json::to_vec(&kinds::json_schema(kind))
                    .expect("a JSON Schema serializes");
                let id = self
                    .mcap
                    .add_schema(kinds::schema_name(kind), SCHEMA_ENCODING, &data)
                    .map_err(|e| self.mcap_err(e))?;
                self.schemas.insert(kind, id);
                id
            }
        };
        let id = self
            .mcap
            .add_channel(schema_id, key, MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(|e| self.mcap_err(e))?;
        self.channels.insert(
            key.to_string(),
            Channel {
                id,
                kind,
                sequence: 0,
            },
        );
        self.counts.channels = self.channels.len();
        Ok(())
    }

    /// Writes the last chunk, the summary and the footer; the file is then complete.
    pub fn finish(mut self) -> Result<RecordCounts, RecordingError> {
        self.mcap.finish().map_err(|e| self.mcap_err(e))?;
        let mut out = self.mcap.into_inner();
        std::io::Write::flush(&mut out).map_err(|source| RecordingError::Io {
            path: self.path.clone(),
            source,
        })?;
        Ok(self.counts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::read;
    use atoc_protocol::{ClockTick, Id, SolveOutcome, SolveReply, WheelCmd, WireFormat, encode};

    fn cmd(seq: u64, stamp_ns: u64) -> Message {
        Message::from(WheelCmd {
            robot: Id::new("ugv0").unwrap(),
            seq,
            stamp_ns,
            omega_dr_radps: 0.1 * seq as f64,
            omega_dl_radps: -0.2,
            delay_ns: 1_000,
        })
    }

    fn tick(step: u64) -> Message {
        Message::from(ClockTick {
            stamp_ns: step * 40_000_000,
            step,
            period_ns: 40_000_000,
        })
    }

    #[test]
    fn a_recording_reads_back_as_written() {
        let dir = std::env::temp_dir().join(format!("atoc-inspect-rw-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.mcap");
        let mut w = RecordingWriter::create(&path, "w1", "atoc/w1/**").unwrap();
        let (cmd_key, clock_key) = ("atoc/w1/ugv/ugv0/cmd", "atoc/w1/clock");
        w.write(clock_key, &tick(0), 100).unwrap();
        w.write(cmd_key, &cmd(0, 0), 101).unwrap();
        w.write(clock_key, &tick(1), 102).unwrap();
        // Postcard off the wire; then garbage; then another type on the cmd key.
        let payload = encode(&cmd(1, 40_000_000), WireFormat::Postcard);
        w.write_sample(cmd_key, "application/postcard;WheelCmd", &payload, 103)
            .unwrap();
        w.write_sample(cmd_key, "application/postcard", b"\x07junk", 104)
            .unwrap();
        w.write(cmd_key, &tick(2), 105).unwrap();
        // No stamp: the last tick's time.
        let reply = Message::from(SolveReply {
            request_id: 1,
            node: Id::new("node0").unwrap(),
            outcome: SolveOutcome::Busy { queue_len: 3 },
        });
        w.write("atoc/w1/nmpc/solve/node0", &reply, 106).unwrap();
        let counts = w.finish().unwrap();
        assert_eq!(
            (
                counts.messages,
                counts.channels,
                counts.undecodable,
                counts.wrong_type
            ),
            (5, 3, 1, 1)
        );
        assert_eq!(counts.per_key[cmd_key], 2);

        let r = read(&path).unwrap();
        assert_eq!(r.world, "w1");
        let got: Vec<(&str, u64, u64)> = r
            .messages
            .iter()
            .map(|m| (m.key.as_str(), m.log_time_ns, m.publish_time_ns))
            .collect();
        assert_eq!(
            got,
            [
                (clock_key, 0, 100),
                (cmd_key, 0, 101),
                (clock_key, 40_000_000, 102),
                (cmd_key, 40_000_000, 103),
                ("atoc/w1/nmpc/solve/node0", 40_000_000, 106),
            ]
        );
        assert_eq!(r.messages[3].msg, cmd(1, 40_000_000));
        assert_eq!(r.messages[4].msg, reply);

        // The plain MCAP reader sees the contract: topics, encodings, schema names.
        let bytes = std::fs::read(&path).unwrap();
        let mut seen = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(m.channel.message_encoding, "json");
            assert_eq!(schema.encoding, "jsonschema");
            let _: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            seen.insert(m.channel.topic.clone(), schema.name.clone());
        }
        assert_eq!(seen[cmd_key], "WheelCmd");
        assert_eq!(seen[clock_key], "ClockTick");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_file_that_is_not_a_recording_is_an_error() {
        let dir = std::env::temp_dir().join(format!("atoc-inspect-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.mcap");
        std::fs::write(&path, b"not an mcap file").unwrap();
        assert!(matches!(read(&path), Err(RecordingError::Mcap { .. })));
        assert!(matches!(
            read(&dir.join("missing.mcap")),
            Err(RecordingError::Io { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
