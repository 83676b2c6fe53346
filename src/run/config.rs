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

    /// One NMPC problem: the compute node solves the agent's (`[agent.nmpc]` weights, bounds,
    /// tolerance, iteration limit, T_s, and `[agent.ddr]`); of its own `[compute_node.nmpc]`
    /// it keeps only its capacity, `max_horizon` and `max_time_s`. [`crate::run::run_chase`]
    /// applies it, so a remote solve is never refused for a problem mismatch inside one run.
    pub fn with_one_problem(mut self) -> Self {
        let node = &mut self.compute_node;
        node.nmpc = atoc_nmpc::NmpcConfig {
            max_horizon: node.nmpc.max_horizon,
            max_time_s: node.nmpc.max_time_s,
            ..self.agent.nmpc
        };
        node.ddr = self.agent.ddr;
        self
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
