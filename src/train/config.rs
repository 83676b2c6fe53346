//! `atoc train`'s TOML: the generator, the GPs and where Algorithm 3's trajectories come from.
//! The robot, the NMPC and the CPU factor are not here: they come from the run config's
//! `[agent]` (the model must be trained for the agent that will use it).

use atoc_allocator::features::FeatureSet;
use atoc_allocator::generate::GeneratorConfig;
use atoc_allocator::model_file::InputTargets;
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
    /// The GPs' inputs: `thesis` (7.1.1.3) or `body_frame` (atoc_allocator::features).
    pub features: FeatureSet,
    pub gp: GpConfig,
    /// What the ω GPs of N < N_max predict: `absolute` (7.1.1.3), `difference`
    /// (`u_N − u_{N_max}`) or `squared_difference` (`(u_N − u_{N_max})²`, the expected input
    /// term of 7.2.1); see atoc_allocator::model_file::InputTargets.
    pub input_targets: InputTargets,
    /// Threads for generation and fitting (0: the machine's cores).
    pub workers: usize,
}

/// The GP fit of `atoc train`: atoc-gp's defaults with an 800-point hyperparameter subset
/// and one start (after the screening of starts on 400 points). On the allocator's data the
/// exact marginal likelihood of 2000 points with 3 starts took ≈ 2 CPU-minutes per GP, 12 GPs
/// ≈ 10 min on 2 cores, against the 120 s budget. On the closed-loop data 1000 points took
/// 99–166 s for the 12 and 800 points 107 s, with the same validation errors.
pub fn default_gp() -> GpConfig {
    let mut gp = GpConfig::default();
    gp.fit.subset_size = 800;
    gp.fit.restarts = 1;
    gp
}

/// The generator of `atoc train`: Algorithm 3 in closed loop (40 periods per point, the
/// target seen through camera-like noise) instead of the thesis's independent draws. Measured
/// on the thesis scenario (docs/allocator.md): regret against the oracle 1010 % → 93 %.
pub fn default_generator() -> GeneratorConfig {
    let mut g = GeneratorConfig::default();
    g.educated.samples_per_point = 40;
    g.educated.closed_loop = true;
    g.educated.target_sigma = [0.005, 0.005, 0.02, 0.02, 0.1];
    g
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
            generator: default_generator(),
            features: FeatureSet::BodyFrame,
            gp: default_gp(),
            input_targets: InputTargets::Absolute,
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
