//! The `compute-node` command line beyond [`ServiceArgs`], and the config it resolves to.

use std::path::PathBuf;

use atoc_bus::ServiceArgs;
use atoc_protocol::Id;
use clap::Args;

use crate::config::{ComputeNodeConfig, ConfigError};

/// Flags that override fields of the config file, and where the report goes.
#[derive(Debug, Clone, Default, PartialEq, Args)]
pub struct ComputeNodeOverrides {
    /// Node id (overrides the configuration's `node`).
    #[arg(long, env = "ATOC_NODE")]
    pub node: Option<String>,
    /// Camera id (overrides `camera_id`): each node's camera needs its own.
    #[arg(long, env = "ATOC_CAMERA_ID")]
    pub camera_id: Option<String>,
    /// Solver threads (overrides the configuration; default one per core).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Do not run the camera (a pure solver node).
    #[arg(long)]
    pub no_camera: bool,
    /// The camera: `model` (the noise model) or `rendered` (rendered frames and AprilTag
    /// detection); overrides `camera.kind`.
    #[arg(long, env = "ATOC_CAMERA_KIND", value_parser = parse_camera_kind)]
    pub camera_kind: Option<crate::camera::CameraKind>,
    /// Write the final report (JSON) to this file; otherwise it is logged.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

impl ComputeNodeOverrides {
    pub fn apply(&self, cfg: &mut ComputeNodeConfig) -> Result<(), ConfigError> {
        if let Some(node) = &self.node {
            cfg.node = Id::new(node.clone()).map_err(|e| ConfigError::Invalid {
                field: "node",
                reason: e.to_string(),
            })?;
        }
        if let Some(c) = &self.camera_id {
            cfg.camera_id = Id::new(c.clone()).map_err(|e| ConfigError::Invalid {
                field: "camera_id",
                reason: e.to_string(),
            })?;
        }
        if let Some(w) = self.workers {
            cfg.workers = Some(w);
        }
        if self.no_camera {
            cfg.enable_camera = false;
        }
        if let Some(kind) = self.camera_kind {
            cfg.camera.kind = kind;
        }
        Ok(())
    }
}

fn parse_camera_kind(s: &str) -> Result<crate::camera::CameraKind, String> {
    match s {
        "model" => Ok(crate::camera::CameraKind::Model),
        "rendered" => Ok(crate::camera::CameraKind::Rendered),
        other => Err(format!("{other:?}: expected model or rendered")),
    }
}

impl ComputeNodeConfig {
    /// What the binary runs: `--config` (defaults without it), then `overrides`; checked.
    pub fn resolve(
        args: &ServiceArgs,
        overrides: &ComputeNodeOverrides,
    ) -> Result<Self, ConfigError> {
        let (mut cfg, _world): (Self, _) =
            args.load_service_config("compute_node", atoc_bus::system::COMPUTE_NODE)?;
        overrides.apply(&mut cfg)?;
        cfg.validate()?;
        Ok(cfg)
    }
}
