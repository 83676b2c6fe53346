//! Encode and decode, postcard (default) or JSON, and the Zenoh encoding strings that tell them
//! apart.
//!
//! Postcard payload: `varint(version) ‖ postcard(Message)`, where `Message` is tagged by its
//! variant index (a varint) and every field follows in declaration order. JSON payload:
//! `{"version":1,"message":{"<Type>":{...}}}` (externally tagged). Decode is strict: the version
//! is checked first, then the whole payload must be exactly one message (JSON may end in
//! whitespace), unknown JSON fields are refused, and [`Message::validate`] must pass.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::kind::MessageKind;
use crate::message::{Message, PROTOCOL_VERSION, Payload};
use crate::validate::ValidationError;

/// Zenoh encoding string of postcard payloads (a custom encoding; Zenoh keeps it verbatim).
pub const POSTCARD_ENCODING: &str = "application/postcard";
/// Zenoh encoding string of JSON payloads (Zenoh's predefined `application/json`).
pub const JSON_ENCODING: &str = "application/json";
/// Also read as JSON (Zenoh's predefined `text/json`).
pub const TEXT_JSON_ENCODING: &str = "text/json";

/// Payload format.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WireFormat {
    /// Compact, positional; the default.
    #[default]
    Postcard,
    /// Readable in Zenoh's own tools.
    Json,
}

impl WireFormat {
    /// The Zenoh encoding string without schema.
    pub const fn encoding_str(self) -> &'static str {
        match self {
            WireFormat::Postcard => POSTCARD_ENCODING,
            WireFormat::Json => JSON_ENCODING,
        }
    }

    /// The Zenoh encoding string, with the message type as schema when given:
    /// `application/json;TruthUav`.
    pub fn encoding(self, kind: Option<MessageKind>) -> String {
        match kind {
            Some(k) => format!("{};{k}", self.encoding_str()),
            None => self.encoding_str().to_owned(),
        }
    }

    /// Reads a Zenoh encoding string (`Encoding::to_string()`): the format and the schema's
    /// message type, if any. Unknown formats and unknown schemas are errors.
    pub fn from_encoding(encoding: &str) -> Result<(WireFormat, Option<MessageKind>), DecodeError> {
        let unknown = || DecodeError::UnknownEncoding(encoding.to_owned());
        let (base, schema) = match encoding.split_once(';') {
            Some((b, s)) => (b, Some(s)),
            None => (encoding, None),
        };
        let format = match base {
            POSTCARD_ENCODING => WireFormat::Postcard,
            JSON_ENCODING | TEXT_JSON_ENCODING => WireFormat::Json,
            _ => return Err(unknown()),
        };
        let kind = match schema {
            None => None,
            Some(s) => Some(s.parse::<MessageKind>().map_err(|_| unknown())?),
        };
        Ok((format, kind))
    }
}

impl fmt::Display for WireFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            WireFormat::Postcard => "postcard",
            WireFormat::Json => "json",
        })
    }
}

impl FromStr for WireFormat {
    type Err = DecodeError;
    /// `postcard` or `json` (for command lines and configs).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "postcard" => Ok(WireFormat::Postcard),
            "json" => Ok(WireFormat::Json),
            _ => Err(DecodeError::UnknownEncoding(s.to_owned())),
        }
    }
}

/// Why a payload was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("{count} bytes after the message")]
    TrailingBytes { count: usize },
    #[error("protocol version {got}, this build speaks {supported}")]
    UnknownVersion { got: u64, supported: u16 },
    #[error("expected a {expected} message, got {got}")]
    WrongType {
        expected: MessageKind,
        got: MessageKind,
    },
    #[error("malformed payload: {0}")]
    Malformed(String),
    #[error("unknown encoding {0:?}")]
    UnknownEncoding(String),
    #[error("invalid message: {0}")]
    Invalid(#[from] ValidationError),
}

impl DecodeError {
    /// A short stable name for counters and logs (`malformed`, `wrong_version`, …).
    pub fn reason(&self) -> &'static str {
        match self {
            DecodeError::TrailingBytes { .. } => "trailing_bytes",
            DecodeError::UnknownVersion { .. } => "wrong_version",
            DecodeError::WrongType { .. } => "wrong_type",
            DecodeError::Malformed(_) => "malformed",
            DecodeError::UnknownEncoding(_) => "unknown_encoding",
            DecodeError::Invalid(v) => v.reason(),
        }
    }
}

#[derive(Serialize)]
struct JsonEnvelopeOut<'a> {
    version: u16,
    message: &'a Message,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonEnvelopeIn {
    #[allow(dead_code)] // checked by `JsonVersion` first
    version: u64,
    message: Message,
}

/// Reads only the version, ignoring the rest, so a newer layout reports its version.
#[derive(Deserialize)]
struct JsonVersion {
    version: u64,
}

/// Encodes `msg`. Does not validate: call [`Message::validate`] (or [`encode_checked`]) if the
/// message may hold NaN; JSON writes non-finite floats as `null`, which decode refuses.
pub fn encode(msg: &Message, format: WireFormat) -> Vec<u8> {
    // Neither serializer can fail on these types: no maps, no unsized sequences, no custom
    // serialize errors. The `expect`s state that invariant; the round-trip tests exercise it.
    match format {
        WireFormat::Postcard => {
            let out = postcard::to_allocvec(&PROTOCOL_VERSION).expect("u16 serializes");
            postcard::to_extend(msg, out).expect("atoc messages serialize to postcard")
        }
        WireFormat::Json => serde_json::to_vec(&JsonEnvelopeOut {
            version: PROTOCOL_VERSION,
            message: msg,
        })
        .expect("atoc messages serialize to JSON"),
    }
}

/// [`Message::validate`], then [`encode`].
pub fn encode_checked(msg: &Message, format: WireFormat) -> Result<Vec<u8>, ValidationError> {
    msg.validate()?;
    Ok(encode(msg, format))
}

/// Decodes one message and validates it.
pub fn decode(bytes: &[u8], format: WireFormat) -> Result<Message, DecodeError> {
    let msg = decode_unvalidated(bytes, format)?;
    msg.validate()?;
    Ok(msg)
}

/// Decodes one message without [`Message::validate`]: for a compute node that must still read
/// a bad request's id to reply `Rejected`. Shape, version and trailing-byte checks still apply.
pub fn decode_unvalidated(bytes: &[u8], format: WireFormat) -> Result<Message, DecodeError> {
    match format {
        WireFormat::Postcard => decode_postcard(bytes),
        WireFormat::Json => decode_json(bytes),
    }
}

/// [`decode`], then the message must be a `T`.
pub fn decode_as<T: Payload>(bytes: &[u8], format: WireFormat) -> Result<T, DecodeError> {
    into_payload(decode(bytes, format)?)
}

/// [`decode`] with the format read from a Zenoh encoding string; a schema suffix must name the
/// decoded message's type.
pub fn decode_with_encoding(bytes: &[u8], encoding: &str) -> Result<Message, DecodeError> {
    let (format, schema) = WireFormat::from_encoding(encoding)?;
    let msg = decode(bytes, format)?;
    if let Some(expected) = schema
        && expected != msg.kind()
    {
        return Err(DecodeError::WrongType {
            expected,
            got: msg.kind(),
        });
    }
    Ok(msg)
}

/// [`decode_with_encoding`], then the message must be a `T`.
pub fn decode_as_with_encoding<T: Payload>(bytes: &[u8], encoding: &str) -> Result<T, DecodeError> {
    into_payload(decode_with_encoding(bytes, encoding)?)
}

/// `msg`'s encoding string for `format`, schema included: what a publisher sets on a sample.
pub fn encoding_for(msg: &Message, format: WireFormat) -> String {
    format.encoding(Some(msg.kind()))
}

fn into_payload<T: Payload>(msg: Message) -> Result<T, DecodeError> {
    T::from_message(msg).map_err(|other| DecodeError::WrongType {
        expected: T::KIND,
        got: other.kind(),
    })
}

fn malformed(e: impl fmt::Display) -> DecodeError {
    DecodeError::Malformed(e.to_string())
}

fn check_version(got: u64) -> Result<(), DecodeError> {
    if got == u64::from(PROTOCOL_VERSION) {
        Ok(())
    } else {
        Err(DecodeError::UnknownVersion {
            got,
            supported: PROTOCOL_VERSION,
        })
    }
}

fn decode_postcard(bytes: &[u8]) -> Result<Message, DecodeError> {
    // Unsigned varints read the same at any width: the u16 written reads back as u64.
    let (version, rest) = postcard::take_from_bytes::<u64>(bytes)
        .map_err(|e| DecodeError::Malformed(format!("version: {e}")))?;
    check_version(version)?;
    let (msg, rest) = postcard::take_from_bytes::<Message>(rest).map_err(malformed)?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes { count: rest.len() });
    }
    Ok(msg)
}

fn decode_json(bytes: &[u8]) -> Result<Message, DecodeError> {
    let probe: JsonVersion = first_json_value(bytes)?.0;
    check_version(probe.version)?;
    let (env, end): (JsonEnvelopeIn, usize) = first_json_value(bytes)?;
    let rest = &bytes[end..];
    if rest
        .iter()
        .any(|b| !matches!(b, b' ' | b'\t' | b'\n' | b'\r'))
    {
        return Err(DecodeError::TrailingBytes { count: rest.len() });
    }
    Ok(env.message)
}

/// The first JSON value in `bytes` and the offset just after it.
fn first_json_value<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Result<(T, usize), DecodeError> {
    let mut stream = serde_json::Deserializer::from_slice(bytes).into_iter::<T>();
    match stream.next() {
        Some(Ok(v)) => Ok((v, stream.byte_offset())),
        Some(Err(e)) => Err(malformed(e)),
        None => Err(DecodeError::Malformed("empty JSON payload".into())),
    }
}
