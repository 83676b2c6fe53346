//! The `world-sim` command line beyond [`ServiceArgs`], and the config it resolves to.

use std::path::Path;

use atoc_bus::ServiceArgs;
use atoc_protocol::ClockMode;
use clap::Args;

use super::config::WorldSimConfig;
use super::error::ServiceError;
use crate::config::RobotConfig;
use crate::scenario::resolve_relative;

/// Flags that override fields of the config file.
#[derive(Debug, Clone, Default, PartialEq, Args)]
pub struct WorldSimOverrides {
    /// Built-in scenario name or scenario TOML file (overrides world.scenario).
    #[arg(long, value_name = "NAME|FILE")]
    pub scenario: Option<String>,
    /// lockstep | realtime (overrides clock; the agents take the same variable).
    #[arg(long, env = "ATOC_CLOCK")]
    pub clock: Option<ClockMode>,
    /// World seed (overrides world.seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Simulated duration in seconds (overrides duration_s).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// The robots: `auto` (one per agent live on the world at start, sets auto_robots) or
    /// ids separated by commas (each like the first `[[world.robot]]`).
    #[arg(long, env = "ATOC_ROBOTS", value_name = "auto|ID,ID,...")]
    pub robots: Option<String>,
}

impl WorldSimOverrides {
    pub fn apply(&self, cfg: &mut WorldSimConfig) {
        if let Some(s) = &self.scenario {
            cfg.world.scenario = s.clone();
        }
        if let Some(c) = self.clock {
            cfg.clock = c;
        }
        if let Some(s) = self.seed {
            cfg.world.seed = s;
        }
        if let Some(d) = self.duration_s {
            cfg.duration_s = Some(d);
        }
        match self.robots.as_deref().map(str::trim) {
            None => {}
            Some("auto") => cfg.auto_robots = true,
            Some(list) => {
                let template = cfg.world.robots.first().cloned().unwrap_or_default();
                cfg.auto_robots = false;
                cfg.world.robots = list
                    .split(',')
                    .map(|id| RobotConfig {
                        id: id.trim().to_string(),
                        ..template.clone()
                    })
                    .collect();
            }
        }
    }
}

impl WorldSimConfig {
    /// What the binary runs: `--config` (defaults without it; a scenario file named there is
    /// relative to the file's folder), then `overrides` (a `--scenario` path is relative to
    /// the working directory), then the world of [`ServiceArgs::world_or`]; checked.
    pub fn resolve(
        args: &ServiceArgs,
        overrides: &WorldSimOverrides,
    ) -> Result<Self, ServiceError> {
        let (mut cfg, _world): (Self, _) =
            args.load_service_config("world_sim", atoc_bus::system::WORLD_SIM)?;
        if let Some(dir) = args.config.as_deref().and_then(Path::parent) {
            cfg.world.scenario = resolve_relative(&cfg.world.scenario, dir);
        }
        overrides.apply(&mut cfg);
        cfg.world.world_id = args.world_or(Some(&cfg.world.world_id));
        cfg.timing()?;
        Ok(cfg)
    }
}
