//! Watching an atoc system over zenoh, the way robotics users do: every sample as a JSON line
//! ([`echo`]), the live services and the keys' rates ([`list`]), and recordings in MCAP
//! ([`recording`], [`recorder`]) that open in Foxglove and read back typed
//! ([`recording::read`]).
//!
//! Decoding is the services' own (`atoc_protocol::decode_with_encoding`, postcard or JSON by
//! the sample's encoding) through one function, [`sample::decode_sample`]; what does not
//! decode is shown or counted, never fatal.

pub mod echo;
pub mod error;
pub mod kinds;
pub mod list;
pub mod recorder;
pub mod recording;
pub mod sample;
pub mod session;

pub use echo::{EchoCounts, EchoOptions, echo};
pub use error::InspectError;
pub use list::{ListOptions, Listing, list};
pub use recorder::{Recorder, RecorderReport};
pub use recording::{Recorded, Recording, RecordingError};
pub use sample::{SampleLine, decode_sample};
