//! The envelope: one enum over every message, and typed access.

use serde::{Deserialize, Serialize};

use crate::kind::MessageKind;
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

crate::kind::with_messages!(envelope);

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
            Message::CameraImage(m) => Some(m.stamp_ns),
        }
    }
}
