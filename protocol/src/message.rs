//! The envelope: one enum over every message, its kind tag, and typed access.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::messages::*;
use crate::validate::ValidationError;

/// Wire protocol version, written first in every payload. Bump it on any change to a
/// message's fields, their order, or the order of [`Message`]'s variants.
pub const PROTOCOL_VERSION: u16 = 2;

/// A message type that travels inside [`Message`].
pub trait Payload: Sized + Into<Message> {
    const KIND: MessageKind;
    /// The payload if `m` is of this type, else `m` back (to try another type or log its
    /// kind). The large `Err` is the caller's own message moved back, not an error object.
    #[allow(clippy::result_large_err)]
    fn from_message(m: Message) -> Result<Self, Message>;
    /// The payload, borrowed, if `m` is of this type.
    fn from_message_ref(m: &Message) -> Option<&Self>;
}

macro_rules! envelope {
    ($($name:ident),+ $(,)?) => {
        /// Every atoc message. Variant order is the postcard tag: append new variants only.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        pub enum Message {
            $($name($name),)+
        }

        /// Which message a [`Message`] holds; its name is the schema suffix of an encoding.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        pub enum MessageKind {
            $($name,)+
        }

        impl MessageKind {
            /// Every kind, in variant order.
            pub const ALL: &'static [MessageKind] = &[$(MessageKind::$name,)+];

            /// The type name, e.g. `"TruthUav"`.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $(MessageKind::$name => stringify!($name),)+
                }
            }
        }

        impl Message {
            /// Which message this is.
            pub fn kind(&self) -> MessageKind {
                match self {
                    $(Message::$name(_) => MessageKind::$name,)+
                }
            }

            /// Value checks (finite floats, consistent sizes); [`crate::decode`] runs them.
            pub fn validate(&self) -> Result<(), ValidationError> {
                match self {
                    $(Message::$name(m) => m.validate(),)+
                }
            }
        }

        $(
            impl From<$name> for Message {
                fn from(m: $name) -> Self {
                    Message::$name(m)
                }
            }

            impl Payload for $name {
                const KIND: MessageKind = MessageKind::$name;
                fn from_message(m: Message) -> Result<Self, Message> {
                    match m {
                        Message::$name(x) => Ok(x),
                        other => Err(other),
                    }
                }
                fn from_message_ref(m: &Message) -> Option<&Self> {
                    match m {
                        Message::$name(x) => Some(x),
                        _ => None,
                    }
                }
            }
        )+
    };
}

envelope!(
    TruthUav,
    TruthUgv,
    EncoderReading,
    WheelCmd,
    CameraUgv,
    CameraUav,
    SolveRequest,
    SolveReply,
    NodeLoad,
    Decision,
    ClockTick,
);

impl Message {
    /// Simulated time the message refers to (ns); `None` for a solve reply.
    pub fn stamp_ns(&self) -> Option<u64> {
        match self {
            Message::TruthUav(m) => Some(m.stamp_ns),
            Message::TruthUgv(m) => Some(m.stamp_ns),
            Message::EncoderReading(m) => Some(m.stamp_ns),
            Message::WheelCmd(m) => Some(m.stamp_ns),
            Message::CameraUgv(m) => Some(m.stamp_ns),
            Message::CameraUav(m) => Some(m.stamp_ns),
            Message::SolveRequest(m) => Some(m.stamp_ns),
            Message::SolveReply(_) => None,
            Message::NodeLoad(m) => Some(m.stamp_ns),
            Message::Decision(m) => Some(m.stamp_ns),
            Message::ClockTick(m) => Some(m.stamp_ns),
        }
    }
}

impl fmt::Display for MessageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Unknown message type name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown message type {0:?}")]
pub struct UnknownKind(pub String);

impl FromStr for MessageKind {
    type Err = UnknownKind;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        MessageKind::ALL
            .iter()
            .copied()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| UnknownKind(s.to_owned()))
    }
}
