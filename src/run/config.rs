//! The configuration of the embedded run: one table per service, as each service's own
//! config file would hold it.

use atoc_agent::AgentConfig;
use atoc_compute_node::ComputeNodeConfig;
use atoc_world_sim::WorldSimConfig;
use serde::{Deserialize, Serialize};

/// The built-in default of `atoc run` (the file is shipped and parsed in a test).
pub const DEFAULT_RUN_TOML: &str = include_str!("../../deploy/config/run.toml");

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    pub world_sim: WorldSimConfig,
    pub compute_node: ComputeNodeConfig,
    /// Template for every robot's agent; `robot` is set from each `[[world_sim.world.robot]]`.
    pub agent: AgentConfig,
    /// Errors are scored after this much simulated time \[s\] (default 5 s: the start-up transient).
    pub transient_s: f64,
    /// Below this planar target speed the heading of motion is undefined (m/s).
    pub heading_min_speed_mps: f64,
    /// Wall time the services get to stop after the world ends \[s\].
    pub shutdown_timeout_s: f64,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            world_sim: WorldSimConfig::default(),
            compute_node: ComputeNodeConfig::default(),
            agent: AgentConfig::default(),
            transient_s: 5.0,
            heading_min_speed_mps: 0.1,
            shutdown_timeout_s: 10.0,
        }
    }
}

impl RunConfig {
    pub fn from_toml_str(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }

    /// One agent config per robot of the world.
    pub fn agents(&self) -> Vec<AgentConfig> {
        self.world_sim
            .world
            .robots
            .iter()
            .map(|r| AgentConfig {
                robot: r.id.clone(),
                ..self.agent.clone()
            })
            .collect()
    }
}
