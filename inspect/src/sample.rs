//! One zenoh sample as one JSON line, whatever its wire format: the one decoding path of
//! `atoc echo` and the recorder.
//!
//! Decoded: `{"key", "encoding", "kind", "message"}`, `message` being the payload struct
//! (e.g. a `WheelCmd`). Undecodable: `{"key", "encoding", "error", "bytes", "base64"}`, the
//! payload's length and, up to [`MAX_BASE64_BYTES`], the payload itself.

use atoc_protocol::{DecodeError, Message, decode_with_encoding};
use base64::Engine;
use serde::Serialize;
use serde::ser::SerializeMap;

use crate::kinds::PayloadJson;

/// Longest undecodable payload shown in full (base64); past it only the length is.
pub const MAX_BASE64_BYTES: usize = 1024;

/// A zenoh sample's key, encoding and payload, copied out of zenoh's callback, with the wall
/// time it arrived.
#[derive(Debug, Clone)]
pub struct OwnedSample {
    pub key: String,
    pub encoding: String,
    pub payload: Vec<u8>,
    /// Wall time at receipt (ns since the UNIX epoch).
    pub received_wall_ns: u64,
}

impl OwnedSample {
    pub fn from_zenoh(sample: &zenoh::sample::Sample) -> Self {
        Self {
            key: sample.key_expr().as_str().to_string(),
            encoding: sample.encoding().to_string(),
            payload: sample.payload().to_bytes().into_owned(),
            received_wall_ns: wall_ns(),
        }
    }

    /// Decodes it ([`decode_sample`]).
    pub fn decode(&self) -> SampleLine<'_> {
        decode_sample(&self.key, &self.encoding, &self.payload)
    }
}

/// Wall time now, ns since the UNIX epoch (0 if the clock is before it).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// What a sample held.
#[derive(Debug, Clone)]
pub enum Content<'a> {
    Message(Message),
    /// Not an atoc message in a known encoding: the reason, and the bytes.
    Undecodable {
        error: DecodeError,
        payload: &'a [u8],
    },
}

/// A sample, decoded; serializes as the JSON line.
#[derive(Debug, Clone)]
pub struct SampleLine<'a> {
    pub key: &'a str,
    pub encoding: &'a str,
    pub content: Content<'a>,
}

/// Decodes a sample's payload by its encoding string (postcard or JSON, as the services
/// publish them; see `atoc_protocol::decode_with_encoding`). Never fails: what does not decode
/// is [`Content::Undecodable`].
pub fn decode_sample<'a>(key: &'a str, encoding: &'a str, payload: &'a [u8]) -> SampleLine<'a> {
    let content = match decode_with_encoding(payload, encoding) {
        Ok(msg) => Content::Message(msg),
        Err(error) => Content::Undecodable { error, payload },
    };
    SampleLine {
        key,
        encoding,
        content,
    }
}

impl SampleLine<'_> {
    /// The decoded message, if any.
    pub fn message(&self) -> Option<&Message> {
        match &self.content {
            Content::Message(m) => Some(m),
            Content::Undecodable { .. } => None,
        }
    }

    /// The line as JSON text (no newline).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a sample line serializes (string keys, finite floats)")
    }
}

impl Serialize for SampleLine<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match &self.content {
            Content::Message(msg) => {
                let mut m = s.serialize_map(Some(4))?;
                m.serialize_entry("key", self.key)?;
                m.serialize_entry("encoding", self.encoding)?;
                m.serialize_entry("kind", msg.kind().as_str())?;
                m.serialize_entry("message", &PayloadJson(msg))?;
                m.end()
            }
            Content::Undecodable { error, payload } => {
                let shown = payload.len() <= MAX_BASE64_BYTES;
                let mut m = s.serialize_map(Some(if shown { 5 } else { 4 }))?;
                m.serialize_entry("key", self.key)?;
                m.serialize_entry("encoding", self.encoding)?;
                m.serialize_entry("error", &error.to_string())?;
                m.serialize_entry("bytes", &payload.len())?;
                if shown {
                    let b64 = base64::engine::general_purpose::STANDARD.encode(payload);
                    m.serialize_entry("base64", &b64)?;
                }
                m.end()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use atoc_protocol::{Id, TruthUgv, WireFormat, encode, encoding_for};
    use serde_json::Value;

    fn truth() -> Message {
        Message::from(TruthUgv {
            stamp_ns: 10_000_000,
            robot: Id::new("ugv0").unwrap(),
            state: [1.0, 2.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        })
    }

    fn line(key: &str, encoding: &str, payload: &[u8]) -> Value {
        serde_json::from_str(&decode_sample(key, encoding, payload).to_json()).unwrap()
    }

    #[test]
    fn both_wire_formats_give_the_same_line_but_the_encoding() {
        let msg = truth();
        let mut lines = Vec::new();
        for format in [WireFormat::Postcard, WireFormat::Json] {
            let enc = encoding_for(&msg, format);
            let v = line("atoc/w/truth/ugv/ugv0", &enc, &encode(&msg, format));
            assert_eq!(v["encoding"], enc.as_str());
            assert_eq!(v["kind"], "TruthUgv");
            assert_eq!(v["message"]["robot"], "ugv0");
            assert_eq!(v["message"]["state"][2], 0.5);
            lines.push(v["message"].clone());
        }
        assert_eq!(lines[0], lines[1]);
    }

    #[test]
    fn undecodable_payloads_are_lines_with_the_reason_and_bytes() {
        let v = line("atoc/w/junk", "application/postcard", &[0xff, 0x00, 0x42]);
        assert_eq!(v["bytes"], 3);
        assert_eq!(v["base64"], "/wBC");
        assert!(v["error"].as_str().unwrap().contains("version"), "{v}");
        assert!(v.get("message").is_none());
        // A JSON payload of another type than its schema suffix.
        let json = encode(&truth(), WireFormat::Json);
        let v = line("atoc/w/x", "application/json;WheelCmd", &json);
        assert!(v["error"].as_str().unwrap().contains("WheelCmd"), "{v}");
        // An encoding that is not ours; a large payload is not copied into the line.
        let big = vec![b'a'; MAX_BASE64_BYTES + 1];
        let v = line("atoc/w/x", "text/plain", &big);
        assert!(v["error"].as_str().unwrap().contains("text/plain"), "{v}");
        assert_eq!(v["bytes"], MAX_BASE64_BYTES + 1);
        assert!(v.get("base64").is_none());
    }
}
