//! Zenoh glue shared by every atoc service: the command-line arguments every binary
//! flattens, session configuration, and typed messaging over `atoc-protocol`.
pub mod acl;
pub mod args;
pub mod binary;
pub mod bus;
pub mod clock;
pub mod config_file;
pub mod error;
pub mod refusals;
pub mod session;
pub mod system;

pub use args::{ServiceArgs, ZenohArgs, ZenohMode};
pub use bus::{BoundedRx, Bus, BusStats, INBOX_CAPACITY, Inbox, Received, bounded};
pub use clock::MonotonicClock;
pub use config_file::{ConfigFileError, load_toml, load_toml_or, parse_toml};
pub use error::BusError;
pub use refusals::Refusals;
pub use session::open;
