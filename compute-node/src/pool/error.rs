//! Why a pool could not start (it has no network: these are its settings and its threads).

use atoc_control::ModelError;
use atoc_nmpc::NmpcError;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum PoolError {
    #[error("invalid pool setting: {field}: {reason}")]
    Config { field: &'static str, reason: String },
    #[error("nmpc: {0}")]
    Nmpc(#[from] NmpcError),
    #[error("ddr model: {0}")]
    Model(#[from] ModelError),
    #[error("starting a worker thread: {0}")]
    Thread(String),
}
