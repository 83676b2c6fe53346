//! Training samples for the allocator's GPs (7.1.1.2) and the dataset that holds them.

use atoc_control::DdrParams;
use atoc_nmpc::NmpcConfig;
use serde::{Deserialize, Serialize};

use crate::features::{FeatureSet, Features, GpInput};
use crate::generator_config::GeneratorConfig;

/// Version of the dataset format (CSV metadata header and columns).
pub const DATASET_VERSION: u32 = 1;

/// Which algorithm produced a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Generator {
    /// Algorithm 2: a random configuration, evolved for some steps under its own solutions.
    Random,
    /// Algorithm 3: around a point of a target trajectory, spread as Table 7.1.
    Educated,
    /// Algorithm 3 in closed loop: the states a robot visits while it chases the trajectory
    /// from a Table 7.1 start, seeing the target through estimation noise.
    ClosedLoop,
}

impl Generator {
    pub const fn as_str(self) -> &'static str {
        match self {
            Generator::Random => "random",
            Generator::Educated => "educated",
            Generator::ClosedLoop => "closed_loop",
        }
    }
}

/// Training or validation: assigned per group, so that an evolved episode (whose samples are
/// strongly correlated) never sits on both sides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    Train,
    Validation,
}

impl Split {
    pub const fn as_str(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Validation => "validation",
        }
    }
}

/// One solve: the inputs the agent would see and what the NMPC returned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Episode (Algorithm 2) or trajectory point (Algorithm 3); the unit of the split.
    pub group: u32,
    pub generator: Generator,
    pub split: Split,
    /// Horizon N of the solve.
    pub horizon: u16,
    /// Step within the episode (Algorithm 2), or sample index at the point (Algorithm 3).
    pub step: u32,
    /// ξ (5.1.2 order: x, y, θ, i_r, ω_r, e_r, i_l, ω_l, e_l).
    pub state: [f64; 9],
    /// ξ_t, u_t: x_t, y_t, θ_t, v_t, ω_t.
    pub target: [f64; 5],
    /// [`crate::Features::gp_input`] of (state, target).
    pub features: [f64; 6],
    /// First input of the solution ω_d*(0) \[rad/s\].
    pub omega_dr_radps: f64,
    pub omega_dl_radps: f64,
    /// Solve time on the agent's processor: measured × `cpu_factor` \[s\].
    pub solve_time_s: f64,
    /// Solver iterations and whether it converged (the status of the solve).
    pub iterations: u32,
    pub converged: bool,
}

/// What a dataset was generated with (the CSV's metadata header).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetMeta {
    pub version: u32,
    pub generator: GeneratorConfig,
    pub nmpc: NmpcConfig,
    pub ddr: DdrParams,
    /// Onboard time = measured × this (the agent's `cpu_factor`).
    pub cpu_factor: f64,
    /// Free text: the machine, the tool version, the scenario of Algorithm 3.
    pub notes: String,
}

impl DatasetMeta {
    /// The metadata of a dataset of this format version, without notes.
    pub fn new(
        generator: GeneratorConfig,
        nmpc: NmpcConfig,
        ddr: DdrParams,
        cpu_factor: f64,
    ) -> Self {
        Self {
            version: DATASET_VERSION,
            generator,
            nmpc,
            ddr,
            cpu_factor,
            notes: String::new(),
        }
    }
}

/// Samples plus the metadata they were made with.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    pub meta: DatasetMeta,
    pub samples: Vec<Sample>,
}

impl Sample {
    /// The GP input of this sample in `set`: the stored 7.1.1.3 columns for `thesis`, else
    /// computed from the stored state and target.
    pub fn input(&self, set: FeatureSet) -> GpInput {
        match set {
            FeatureSet::Thesis => GpInput::from_slice(&self.features),
            _ => Features::from_arrays(&self.state, &self.target).input(set),
        }
    }
}

impl Dataset {
    /// Horizons present, ascending.
    pub fn horizons(&self) -> Vec<u16> {
        let mut h: Vec<u16> = self.samples.iter().map(|s| s.horizon).collect();
        h.sort_unstable();
        h.dedup();
        h
    }

    /// The samples of one horizon and split, in dataset order.
    pub fn select(&self, horizon: u16, split: Split) -> impl Iterator<Item = &Sample> {
        self.samples
            .iter()
            .filter(move |s| s.horizon == horizon && s.split == split)
    }
}

impl Dataset {
    /// The dataset the [`crate::model_file::InputTargets::Difference`] GPs train on: for every
    /// N < N_max, ω_dr and ω_dl become `u_N − u_{N_max}` of the N_max sample solved from the
    /// same state (same group and step; unpaired samples are dropped). N_max is unchanged.
    pub fn with_difference_targets(&self) -> Dataset {
        self.with_paired_targets(|d| d)
    }

    /// The dataset the [`crate::model_file::InputTargets::SquaredDifference`] GPs train on: as
    /// [`Self::with_difference_targets`], with each difference squared, `(u_N − u_{N_max})²`
    /// per wheel. A GP's mean is then `E[(u_N − u_{N_max})² | features]`, the input term of
    /// eq. 7.2.1 in expectation.
    pub fn with_squared_difference_targets(&self) -> Dataset {
        self.with_paired_targets(|d| d * d)
    }

    /// For every N < N_max, ω_dr and ω_dl become `f(u_N − u_{N_max})` of the N_max sample
    /// solved from the same state (same group, step, state and target; unpaired samples are
    /// dropped). N_max is unchanged.
    fn with_paired_targets(&self, f: impl Fn(f64) -> f64) -> Dataset {
        let Some(&n_max) = self.horizons().last() else {
            return self.clone();
        };
        let reference: std::collections::HashMap<(u32, u32), &Sample> = self
            .samples
            .iter()
            .filter(|s| s.horizon == n_max)
            .map(|s| ((s.group, s.step), s))
            .collect();
        let samples = self
            .samples
            .iter()
            .filter_map(|s| {
                if s.horizon == n_max {
                    return Some(s.clone());
                }
                let r = reference.get(&(s.group, s.step))?;
                (r.state == s.state && r.target == s.target).then(|| Sample {
                    omega_dr_radps: f(s.omega_dr_radps - r.omega_dr_radps),
                    omega_dl_radps: f(s.omega_dl_radps - r.omega_dl_radps),
                    ..s.clone()
                })
            })
            .collect();
        Dataset {
            meta: self.meta.clone(),
            samples,
        }
    }
}
