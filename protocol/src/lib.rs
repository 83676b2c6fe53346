//! atoc wire protocol: messages, key expressions and codec. No I/O, no Zenoh dependency: the
//! services map [`WireFormat`] to Zenoh encodings with [`WireFormat::encoding`] and
//! [`WireFormat::from_encoding`].
//!
//! This crate is the authority on keys and messages.
//!
//! # Keys
//!
//! All keys are under `atoc/<world>/`; build them with [`Keys`], parse them with [`parse_key`].
//! Ids (`<world>`, `<robot>`, `<cam>`, `<node>`, `<id>`) are [`Id`]s: one key chunk each.
//!
//! | key | message | published by |
//! |---|---|---|
//! | `truth/uav` | [`TruthUav`] | world-sim |
//! | `truth/ugv/<robot>` | [`TruthUgv`] | world-sim |
//! | `ugv/<robot>/encoders` | [`EncoderReading`] | world-sim |
//! | `ugv/<robot>/cmd` | [`WheelCmd`] | agent |
//! | `camera/<cam>/ugv/<robot>` | [`CameraUgv`] | compute-node (camera) |
//! | `camera/<cam>/uav` | [`CameraUav`] | compute-node (camera) |
//! | `camera/<cam>/image` | [`CameraImage`] (decimated frames of the rendered camera) | compute-node (camera) |
//! | `nmpc/solve/<node>` | query [`SolveRequest`], reply [`SolveReply`] | agent queries; compute-node `<node>` replies (queryable) |
//! | `compute/<node>/load` | [`NodeLoad`] | compute-node |
//! | `agent/<robot>/decision` | [`Decision`] | agent |
//! | `clock` | [`ClockTick`] | world-sim |
//! | `alive/<role>/<id>` | liveliness token, no payload; role ∈ `world-sim`, `compute-node`, `agent`, `router` ([`Role`]) | every service |
//!
//! Who may write and read each key is this table as data ([`TABLE`], [`Principal::grants`]):
//! the router's access control is generated from it (`atoc certs`, docs/security.md).
//!
//! Each compute node has its own solve key because Zenoh does not balance queries: the agent
//! lists nodes with a liveliness query on [`Keys::alive_role`]`(Role::ComputeNode)`, reads their
//! [`NodeLoad`], and sends each request to one node's key.
//!
//! # Payloads
//!
//! Every payload is a [`Message`] with the [`PROTOCOL_VERSION`]. [`encode`] / [`decode`] take a
//! [`WireFormat`]: postcard (default, encoding string `application/postcard`) or JSON
//! (`application/json`), each optionally with the message type as schema,
//! `application/json;TruthUav`. A receiver reads the format from the sample's encoding string
//! with [`decode_with_encoding`]. Stamps (`stamp_ns`) are simulated time in nanoseconds; all
//! other quantities are SI, the unit in the field name.
//!
//! Decoding is strict and typed ([`DecodeError`]): unknown versions, trailing bytes, wrong
//! message types, malformed bytes, unknown encodings, and values that fail
//! [`Message::validate`] (non-finite floats, inconsistent sizes) are all errors, never panics.
//!
//! ```
//! use atoc_protocol::*;
//!
//! let keys = Keys::new("w")?;
//! let robot = Id::new("r1")?;
//! let cmd = WheelCmd {
//!     robot: robot.clone(),
//!     seq: 1,
//!     stamp_ns: 40_000_000,
//!     omega_dr_radps: 2.0,
//!     omega_dl_radps: 1.5,
//!     delay_ns: 3_000_000,
//! };
//! // Publisher: key, payload, encoding string.
//! let key = keys.wheel_cmd(&robot);
//! let msg = Message::from(cmd.clone());
//! let payload = encode_checked(&msg, WireFormat::Json)?;
//! let encoding = encoding_for(&msg, WireFormat::Json);
//! assert_eq!((key.as_str(), encoding.as_str()), ("atoc/w/ugv/r1/cmd", "application/json;WheelCmd"));
//! // Subscriber: which key, then the typed message.
//! assert_eq!(keys.parse(&key)?, KeyKind::WheelCmd { robot });
//! assert_eq!(decode_as_with_encoding::<WheelCmd>(&payload, &encoding)?, cmd);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod access;
mod codec;
mod horizon;
mod id;
mod key_error;
mod keys;
mod kind;
mod message;
mod messages;
mod validate;

pub use access::{Grant, Op, Party, Principal, PrincipalError, Row, Scope, TABLE, expr_matches};
pub use codec::{
    DecodeError, JSON_ENCODING, POSTCARD_ENCODING, TEXT_JSON_ENCODING, WireFormat, decode,
    decode_as, decode_as_with_encoding, decode_unvalidated, decode_with_encoding, encode,
    encode_checked, encoding_for,
};
pub use horizon::{Horizon, HorizonError};
pub use id::{Id, MAX_ID_LEN, validate_id};
pub use keys::{DEFAULT_WORLD, KeyError, KeyKind, Keys, ParsedKey, ROOT, Role, parse_key};
pub use kind::{MessageKind, UnknownKind};
pub use message::{Message, PROTOCOL_VERSION, Payload};
pub use messages::*;
pub use validate::ValidationError;
