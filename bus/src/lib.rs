//! Zenoh glue shared by every atoc service: the command-line arguments every binary
//! flattens, session configuration, and typed messaging over `atoc-protocol`.
pub mod args;
pub mod binary;
pub mod bus;
pub mod error;
pub mod session;

pub use args::{ZenohArgs, ZenohMode};
pub use bus::{Bus, BusStats, Inbox, Received};
pub use error::BusError;
pub use session::open;
