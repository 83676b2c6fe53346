//! Errors of the compute-node service.

use atoc_bus::BusError;
use atoc_control::ModelError;
use atoc_nmpc::NmpcError;
use thiserror::Error;

use crate::camera::CameraError;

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
    #[error("ddr model: {0}")]
    Model(#[from] ModelError),
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("starting a worker thread: {0}")]
    Thread(String),
}
