//! The configuration of the embedded run: one table per service, as each service's own
//! config file would hold it.

use atoc_agent::AgentConfig;
use atoc_compute_node::ComputeNodeConfig;
use atoc_world_sim::WorldSimConfig;
use serde::{Deserialize, Serialize};

/// The built-in default of `atoc run`: the system file every service reads.
pub const DEFAULT_RUN_TOML: &str = atoc_bus::system::SYSTEM_TOML;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    pub world_sim: WorldSimConfig,
    pub compute_node: ComputeNodeConfig,
    /// Template for every robot's agent; `robot` is set from each `[[world_sim.world.robot]]`.
    pub agent: AgentConfig,
    /// Wall time the services get to stop after the world ends \[s\].
    pub shutdown_timeout_s: f64,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            world_sim: WorldSimConfig::default(),
            compute_node: ComputeNodeConfig::default(),
            agent: AgentConfig::default(),
            shutdown_timeout_s: 10.0,
        }
    }
}

impl RunConfig {
    /// A system file (`[system]` placed into each service's table, see [`atoc_bus::system`]).
    pub fn from_toml_str(text: &str) -> Result<Self, String> {
        let table: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        Self::from_system_table(&table)
    }

    pub fn from_system_table(table: &toml::Table) -> Result<Self, String> {
        use atoc_bus::system::{AGENT, COMPUTE_NODE, WORLD_SIM, section};
        let extra = ["shutdown_timeout_s"];
        let mut t = toml::Table::new();
        for (name, shares) in [
            ("world_sim", WORLD_SIM),
            ("compute_node", COMPUTE_NODE),
            ("agent", AGENT),
        ] {
            t.insert(
                name.into(),
                toml::Value::Table(section(table, name, shares, &extra)?),
            );
        }
        if let Some(v) = table.get("shutdown_timeout_s") {
            t.insert("shutdown_timeout_s".into(), v.clone());
        }
        let mut cfg: Self = toml::Value::Table(t)
            .try_into()
            .map_err(|e: toml::de::Error| e.to_string())?;
        cfg.agent.apply_cpu_profile().map_err(|e| e.to_string())?;
        Ok(cfg)
    }

    /// Runs on the named onboard processor: its `cpu_factor`, its built-in model when the
    /// built-in one is in use, and its offload penalty `c_ext`
    /// ([`atoc_agent::CpuProfile::c_ext`]).
    pub fn with_cpu_profile(mut self, p: atoc_agent::CpuProfile) -> Self {
        self.agent.set_cpu_profile(p);
        self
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

#[cfg(test)]
mod tests {
    use super::*;
    use atoc_agent::CpuProfile;
    use atoc_agent::policy::{BUILTIN_MODEL, builtin_model_bytes, from_config};
    use atoc_allocator::model_file::AllocatorModel;

    /// The models in models/ are the ones the shipped run config uses, trained for its
    /// problem: a change of the NMPC, the robot or the CPU factor must retrain them, and this
    /// test is what says so.
    #[test]
    fn the_shipped_models_fit_the_shipped_run_config() {
        let base = RunConfig::from_toml_str(DEFAULT_RUN_TOML).unwrap();
        assert_eq!(base.agent.policy.allocator.model, BUILTIN_MODEL);
        for profile in [CpuProfile::Pi4, CpuProfile::SlowSbc] {
            let cfg = base.clone().with_cpu_profile(profile).with_one_problem();
            let model = AllocatorModel::from_bytes(builtin_model_bytes(profile))
                .unwrap_or_else(|e| panic!("{}: {e}", profile.name()));
            let mut agent = cfg.agents()[0].clone();
            agent.policy.kind = atoc_agent::PolicyKind::Allocator;
            let agent = &agent;
            assert_eq!(
                model.meta.cpu_factor,
                agent.cpu_factor,
                "{}",
                profile.name()
            );
            assert_eq!(model.meta.ddr, agent.ddr, "{}", profile.name());
            assert!(
                model.meta.train_config.is_some(),
                "the file records its config"
            );
            // Calibrated on audited runs at a seed apart from the evaluated ones (models/README.md).
            let cal = model.meta.calibration.as_ref().unwrap_or_else(|| {
                panic!(
                    "{}: not calibrated (atoc calibrate --write)",
                    profile.name()
                )
            });
            assert!(
                cal.fitted_on.contains("--seed 101") && cal.fitted_on.contains(profile.name()),
                "{}: {}",
                profile.name(),
                cal.fitted_on
            );
            assert_eq!(
                cal.time_floor_s.len(),
                model.meta.horizons.len(),
                "{}: time floors from the calibration's audited runs",
                profile.name()
            );
            assert!(
                model.meta.problem_fingerprint() == agent.nmpc.problem_fingerprint(&agent.ddr),
                "{}: the model's problem is the run's",
                profile.name()
            );
            from_config(agent).unwrap_or_else(|e| panic!("{}: {e}", profile.name()));

            // A changed problem is refused with a reason.
            let mut changed = agent.clone();
            changed.nmpc.weights.r_right *= 2.0;
            let err = from_config(&changed)
                .err()
                .expect("a changed problem is refused");
            assert!(err.to_string().contains("NMPC settings"), "{err}");
        }
    }

    #[test]
    fn a_factor_without_a_profile_has_no_built_in_model() {
        let base = RunConfig::from_toml_str(DEFAULT_RUN_TOML).unwrap();
        let mut other = base.agents()[0].clone();
        other.policy.kind = atoc_agent::PolicyKind::Allocator;
        other.cpu_factor = 3.0;
        let err = from_config(&other).err().expect("refused");
        assert!(err.to_string().contains("no built-in model"), "{err}");
    }
}
