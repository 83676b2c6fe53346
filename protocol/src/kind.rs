//! Which message a payload holds, and the one list of message types.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Calls `$m!` with every message type, in wire order (the postcard tag): append new
/// messages only. [`MessageKind`] here, the envelope in `message.rs` and the per-type JSON of
/// `atoc-inspect` are all made from it.
#[doc(hidden)]
#[macro_export]
macro_rules! with_messages {
    ($m:ident) => {
        $m!(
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
            CameraImage,
        );
    };
}
pub(crate) use with_messages;

macro_rules! kinds {
    ($($name:ident),+ $(,)?) => {
        /// Which message a [`crate::Message`] holds; its name is the schema suffix of an
        /// encoding.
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
    };
}
with_messages!(kinds);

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
