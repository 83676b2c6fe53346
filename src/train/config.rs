//! `atoc train`'s TOML: the generator, the GPs and where Algorithm 3's trajectories come from.
//! The robot, the NMPC and the CPU factor are not here: they come from the run config's
//! `[agent]` (the model must be trained for the agent that will use it).

use atoc_allocator::generate::GeneratorConfig;
use atoc_gp::GpConfig;
use serde::{Deserialize, Serialize};

/// The built-in default (the file is shipped and parsed in a test).
pub const DEFAULT_TRAIN_TOML: &str = include_str!("../../deploy/config/train.toml");

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Scenarios whose ground projection Algorithm 3 samples around (built-in names or files).
    pub scenarios: Vec<String>,
    pub generator: GeneratorConfig,
    pub gp: GpConfig,
    /// Threads for generation and fitting (0: the machine's cores).
    pub workers: usize,
}

/// The GP fit of `atoc train`: atoc-gp's defaults with a 1000-point hyperparameter subset
/// and one start (after the screening of starts on 400 points). On the allocator's data the
/// exact marginal likelihood of 2000 points with 3 starts took ≈ 2 CPU-minutes per GP, 12 GPs
/// ≈ 10 min on 2 cores, against the 120 s budget; 1000 points are 8× cheaper per evaluation.
pub fn default_gp() -> GpConfig {
    let mut gp = GpConfig::default();
    gp.fit.subset_size = 1000;
    gp.fit.restarts = 1;
    gp
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            scenarios: [
                "thesis",
                "hover_line",
                "figure_eight",
                "random_waypoints",
                "arc_spiral",
            ]
            .map(String::from)
            .to_vec(),
            generator: GeneratorConfig::default(),
            gp: default_gp(),
            workers: 0,
        }
    }
}

impl TrainConfig {
    pub fn from_toml_str(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }

    /// `--quick`: a tenth of the thesis's samples and smaller GPs, for a first look in
    /// seconds (the figures of the report are then not the thesis's).
    pub fn quick(mut self) -> Self {
        self.generator.samples_per_horizon = 1336;
        self.gp.fit.subset_size = self.gp.fit.subset_size.min(500);
        if let atoc_gp::Solver::Sparse { inducing, .. } = &mut self.gp.solver {
            *inducing = (*inducing).min(300);
        }
        self
    }
}
