//! Errors of the compute-node service.

use atoc_bus::BusError;
use atoc_nmpc::NmpcError;
use thiserror::Error;

use crate::camera::CameraError;
use crate::config::ConfigError;
use crate::pool::PoolError;

/// What stops a compute node from starting (at run time it only counts and logs).
#[derive(Debug, Error)]
pub enum ServiceError {
    #[error("invalid configuration: {field}: {reason}")]
    Config { field: &'static str, reason: String },
    #[error("configuration file: {0}")]
    Toml(String),
    #[error("camera: {0}")]
    Camera(#[from] CameraError),
    #[error("nmpc: {0}")]
    Nmpc(#[from] NmpcError),
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("pool: {0}")]
    Pool(#[from] PoolError),
}

impl From<ConfigError> for ServiceError {
    fn from(e: ConfigError) -> Self {
        match e {
            ConfigError::Invalid { field, reason } => Self::Config { field, reason },
            ConfigError::Camera(e) => Self::Camera(e),
            ConfigError::Nmpc(e) => Self::Nmpc(e),
            ConfigError::File(e) => Self::Toml(e.to_string()),
            ConfigError::Toml(e) => Self::Toml(e),
        }
    }
}
