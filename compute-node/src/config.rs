//! Configuration of the compute-node service (serde TOML, unknown fields rejected, every field
//! defaulted; example: `deploy/config/compute-node.toml`).
//!
//! ```toml
//! node = "node0"
//! camera_id = "cam0"
//! workers = 2            # omitted: one per available core
//! queue_capacity = 8
//! load_rate_hz = 10.0
//! [camera]
//! rate_hz = 30.0
//! [nmpc]
//! max_horizon = 200
//! ```

use atoc_bus::ConfigFileError;
use atoc_control::DdrParams;
use atoc_nmpc::{NmpcConfig, NmpcError};
use atoc_protocol::Id;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::camera::{CameraConfig, CameraError};

/// A configuration that cannot be read or is out of range; the field is named.
#[derive(Debug, Error)]
pub enum ConfigError {
    #[error(transparent)]
    File(#[from] ConfigFileError),
    #[error("configuration file: {0}")]
    Toml(String),
    #[error("invalid configuration: {field}: {reason}")]
    Invalid { field: &'static str, reason: String },
    #[error("camera: {0}")]
    Camera(#[from] CameraError),
    #[error("nmpc: {0}")]
    Nmpc(#[from] NmpcError),
}

/// Everything one compute node needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ComputeNodeConfig {
    /// Node id: the solve key `nmpc/solve/<node>`, the token `alive/compute-node/<node>` and
    /// the load key `compute/<node>/load`. Default `node0`.
    pub node: Id,
    /// Camera id of the estimates `camera/<cam>/...`. Default `cam0`.
    pub camera_id: Id,
    /// The camera pipeline (detector noise, filters, projection).
    pub camera: CameraConfig,
    /// The NMPC every worker solves. `max_horizon` bounds the accepted requests; `max_time_s`,
    /// if set, caps every request's time budget (the request's deadline sets it otherwise).
    pub nmpc: NmpcConfig,
    /// The nominal DDR model the NMPC predicts with. Default Table 3.2.
    pub ddr: DdrParams,
    /// Solver threads; omitted (`None`): one per available core.
    pub workers: Option<usize>,
    /// Requests that may wait for a worker; one more gets `Busy` at once. Default 8.
    pub queue_capacity: usize,
    /// Rate of the `NodeLoad` publication, Hz. Default 10.
    pub load_rate_hz: f64,
    /// Run the camera (subscribe to the truth, publish estimates on each tick). Default true.
    pub enable_camera: bool,
    /// Serve NMPC requests (queryable, liveliness token, load). Default true.
    pub enable_pool: bool,
    /// Seed of the camera's detector noise. Default 0.
    pub seed: u64,
}

impl Default for ComputeNodeConfig {
    fn default() -> Self {
        Self {
            node: Id::new("node0").expect("valid id"),
            camera_id: Id::new("cam0").expect("valid id"),
            camera: CameraConfig::default(),
            nmpc: NmpcConfig::default(),
            ddr: DdrParams::thesis(),
            workers: None,
            queue_capacity: 8,
            load_rate_hz: 10.0,
            enable_camera: true,
            enable_pool: true,
            seed: 0,
        }
    }
}

/// Upper bound on `workers` (a thread and a solver each; more is a typo).
pub const MAX_WORKERS: usize = 1024;
/// Upper bound on `queue_capacity` (also bounds `NodeLoad`'s u32 fields).
pub const MAX_QUEUE_CAPACITY: usize = 1 << 20;

fn invalid(field: &'static str, reason: String) -> ConfigError {
    ConfigError::Invalid { field, reason }
}

impl ComputeNodeConfig {
    /// The fingerprint of the problem this node solves: a request must carry the same.
    pub fn problem_fingerprint(&self) -> u64 {
        self.nmpc.problem_fingerprint(&self.ddr)
    }

    /// Parses a TOML document and validates it.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let cfg: Self = atoc_bus::parse_toml(text).map_err(ConfigError::Toml)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The worker count: `workers`, or the available cores (1 if unknown).
    pub fn worker_count(&self) -> usize {
        self.workers.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
    }

    /// Checks every field (the camera's and the NMPC's included).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.camera.validate()?;
        self.nmpc.validate()?;
        if !self.ddr.is_valid() {
            return Err(invalid(
                "ddr",
                "wheel or geometry parameters not finite or not positive".into(),
            ));
        }
        if usize::from(u16::MAX) < self.nmpc.max_horizon {
            return Err(invalid(
                "nmpc.max_horizon",
                format!(
                    "{} > {} (requests carry a u16)",
                    self.nmpc.max_horizon,
                    u16::MAX
                ),
            ));
        }
        if let Some(w) = self.workers
            && !(1..=MAX_WORKERS).contains(&w)
        {
            return Err(invalid("workers", format!("{w} not in 1..={MAX_WORKERS}")));
        }
        if !(1..=MAX_QUEUE_CAPACITY).contains(&self.queue_capacity) {
            return Err(invalid(
                "queue_capacity",
                format!("{} not in 1..={MAX_QUEUE_CAPACITY}", self.queue_capacity),
            ));
        }
        if !(self.load_rate_hz.is_finite() && self.load_rate_hz > 0.0 && self.load_rate_hz <= 1e4) {
            return Err(invalid(
                "load_rate_hz",
                format!("{} not in (0, 1e4]", self.load_rate_hz),
            ));
        }
        Ok(())
    }
}
