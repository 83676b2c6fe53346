//! Typed errors of the world-sim service.

use atoc_bus::{BusError, ConfigFileError};
use atoc_control::check::InvalidValue;
use thiserror::Error;

use crate::error::{ScenarioError, WorldError};

/// Why the service could not start or had to stop. Bad commands are not errors: they are
/// counted in [`WorldReport::rejected_commands`](super::report::WorldReport::rejected_commands)
/// and the run goes on.
#[derive(Debug, Error)]
pub enum ServiceError {
    #[error(transparent)]
    ConfigFile(#[from] ConfigFileError),
    #[error("world-sim config TOML: {0}")]
    ConfigParse(String),
    #[error("invalid world-sim config: {0}")]
    InvalidConfig(String),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    World(#[from] WorldError),
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The bus publishes under one world and the config names another: refuse rather than
    /// run a world nobody listens to.
    #[error("the bus is for world {bus:?} but the config's world_id is {config:?}")]
    WorldMismatch { bus: String, config: String },
}

impl From<InvalidValue> for ServiceError {
    fn from(e: InvalidValue) -> Self {
        Self::InvalidConfig(e.to_string())
    }
}

impl ServiceError {
    pub(crate) fn invalid(msg: impl Into<String>) -> Self {
        Self::InvalidConfig(msg.into())
    }
    pub(crate) fn zenoh(e: impl std::fmt::Display) -> Self {
        Self::Bus(BusError::Zenoh(e.to_string()))
    }
}
