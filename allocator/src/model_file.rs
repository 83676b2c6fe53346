//! The model file the agent loads: the GP bank plus what it was trained for (horizons,
//! features, the NMPC and robot it imitates, the CPU factor its times are scaled by).
//!
//! Format: one JSON object `{"version":1,"meta":{…},"bank":{…}}`, where `bank` is the
//! [`GpBank::to_bytes`] JSON nested as a value (so it carries its own version too). Reading
//! checks the file version first, then parses strictly (unknown fields and trailing bytes are
//! errors), then checks that the bank matches the metadata.

use atoc_control::DdrParams;
use atoc_gp::{GpBank, GpKey, GpOutput, PredictWorkspace};
use atoc_nmpc::NmpcConfig;
use serde::{Deserialize, Serialize};

use crate::calibration::InputCalibration;
use crate::dataset::{Dataset, Split};
use crate::error::AllocatorError;
use crate::features::FeatureSet;
use crate::select::Candidate;

/// Version of the model file written by [`AllocatorModel::to_bytes`].
pub const MODEL_FILE_VERSION: u32 = 1;

/// What the input GPs of the shorter horizons predict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InputTargets {
    /// The first input u_N itself (7.1.1.3).
    #[default]
    Absolute,
    /// For N < N_max the difference `u_N − u_{N_max}` of the same state's solves, the quantity
    /// the cost 7.2.1 weighs: `u_N` is then predicted as the N_max prediction plus it. The
    /// shared part of the two inputs (where the target is, how fast the wheels turn) no longer
    /// enters the difference twice with independent errors.
    Difference,
    /// For N < N_max the squared difference `(u_N − u_{N_max})²` per wheel: the GP mean is
    /// the expected input term of eq. 7.2.1 given the features, so a state where the
    /// horizons sometimes disagree by a lot is priced by how often and how much, not by a
    /// mean difference that averages those cases away. `u_N` is then unknown and reported
    /// as the N_max prediction ([`Candidate::input_sq_radps2`] carries the term).
    SquaredDifference,
}

/// What the bank was trained for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelMeta {
    /// Candidate horizons, strictly ascending.
    pub horizons: Vec<u16>,
    /// The GPs' inputs (files without it are `thesis`).
    #[serde(default)]
    pub feature_set: FeatureSet,
    /// GP input order; must equal the set's [`FeatureSet::names`].
    pub feature_names: Vec<String>,
    /// What the ω GPs of N < N_max predict (files without it: `absolute`).
    #[serde(default)]
    pub input_targets: InputTargets,
    /// Predicted times are onboard times: measured × this.
    pub cpu_factor: f64,
    pub nmpc: NmpcConfig,
    pub ddr: DdrParams,
    pub dataset_seed: u64,
    pub n_train: usize,
    pub n_validation: usize,
    pub notes: String,
    /// The training configuration the model was made with (`atoc train`'s TOML, as JSON), so
    /// that a shipped model says how to make it again.
    #[serde(default)]
    pub train_config: Option<serde_json::Value>,
    /// The input-term calibration fitted on audited runs (`atoc calibrate`); `None`: eq.
    /// 7.2.1 as written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<InputCalibration>,
}

impl ModelMeta {
    /// The fingerprint of the NMPC problem the model imitates (weights, bounds, tolerance,
    /// iteration limit, T_s, robot; not the horizon bound or time budget).
    pub fn problem_fingerprint(&self) -> u64 {
        self.nmpc.problem_fingerprint(&self.ddr)
    }

    /// The metadata of a bank fitted on `ds` (every horizon of the dataset) with `set`.
    pub fn for_dataset(ds: &Dataset, set: FeatureSet, notes: impl Into<String>) -> Self {
        let count = |split: Split| ds.samples.iter().filter(|s| s.split == split).count();
        Self {
            horizons: ds.horizons(),
            feature_set: set,
            feature_names: set.names().iter().map(|s| s.to_string()).collect(),
            input_targets: InputTargets::Absolute,
            cpu_factor: ds.meta.cpu_factor,
            nmpc: ds.meta.nmpc,
            ddr: ds.meta.ddr,
            dataset_seed: ds.meta.generator.seed,
            n_train: count(Split::Train),
            n_validation: count(Split::Validation),
            notes: notes.into(),
            train_config: None,
            calibration: None,
        }
    }
}

/// A bank checked against its metadata.
#[derive(Debug, Clone)]
pub struct AllocatorModel {
    pub meta: ModelMeta,
    pub bank: GpBank,
}

#[derive(Serialize)]
struct FileRef<'a> {
    version: u32,
    meta: &'a ModelMeta,
}

#[derive(Deserialize)]
struct VersionProbe {
    version: u32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileData {
    #[allow(dead_code)] // checked by the probe
    version: u32,
    meta: ModelMeta,
    bank: serde_json::Value,
}

fn key(horizon: u16, output: GpOutput) -> GpKey {
    GpKey {
        horizon: u32::from(horizon),
        output,
    }
}

impl AllocatorModel {
    /// Checks: horizons non-empty and strictly ascending, feature names those of this build,
    /// `cpu_factor` finite and > 0, a calibration valid for the horizons, bank dimension that of the feature set, and the bank holds exactly the three
    /// outputs of every horizon (nothing else).
    pub fn new(meta: ModelMeta, bank: GpBank) -> Result<Self, AllocatorError> {
        if meta.horizons.is_empty() {
            return Err(AllocatorError::Empty(
                "horizons in the model metadata".into(),
            ));
        }
        if meta.horizons.windows(2).any(|w| w[0] >= w[1]) {
            return Err(AllocatorError::invalid(
                "meta.horizons",
                format!("{:?} (must be strictly ascending)", meta.horizons),
            ));
        }
        if meta.feature_names.iter().map(String::as_str).ne(meta
            .feature_set
            .names()
            .iter()
            .copied())
        {
            return Err(AllocatorError::invalid(
                "meta.feature_names",
                format!(
                    "{:?} (this build computes {:?} for {:?})",
                    meta.feature_names,
                    meta.feature_set.names(),
                    meta.feature_set
                ),
            ));
        }
        if !(meta.cpu_factor.is_finite() && meta.cpu_factor > 0.0) {
            return Err(AllocatorError::invalid(
                "meta.cpu_factor",
                format!("{} (must be finite and > 0)", meta.cpu_factor),
            ));
        }
        if let Some(c) = &meta.calibration {
            c.validate(meta.horizons.len())?;
        }
        if bank.dim() != meta.feature_set.dim() {
            return Err(AllocatorError::invalid(
                "bank",
                format!(
                    "input dimension {} ({:?} features have {})",
                    bank.dim(),
                    meta.feature_set,
                    meta.feature_set.dim()
                ),
            ));
        }
        for &h in &meta.horizons {
            for o in GpOutput::ALL {
                if bank.index_of(key(h, o)).is_none() {
                    return Err(AllocatorError::invalid(
                        "bank",
                        format!("no GP for {}", key(h, o)),
                    ));
                }
            }
        }
        if bank.len() != meta.horizons.len() * GpOutput::ALL.len() {
            return Err(AllocatorError::invalid(
                "bank",
                format!(
                    "{} GPs for horizons {:?} (expected 3 per horizon)",
                    bank.len(),
                    meta.horizons
                ),
            ));
        }
        Ok(Self { meta, bank })
    }

    /// The model file (JSON, see the module docs).
    pub fn to_bytes(&self) -> Vec<u8> {
        let head = serde_json::to_vec(&FileRef {
            version: MODEL_FILE_VERSION,
            meta: &self.meta,
        })
        .expect("model metadata serializes");
        let bank = self.bank.to_bytes();
        // `head` is `{…}`: reopen it to append the bank as a nested value.
        let mut out = Vec::with_capacity(head.len() + bank.len() + 10);
        out.extend_from_slice(&head[..head.len() - 1]);
        out.extend_from_slice(b",\"bank\":");
        out.extend_from_slice(&bank);
        out.push(b'}');
        out
    }

    /// Reads [`Self::to_bytes`]: [`AllocatorError::UnsupportedVersion`] for another file
    /// version, [`AllocatorError::Decode`] for anything that is not exactly such a file, then
    /// the checks of [`Self::new`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, AllocatorError> {
        let decode = |e: serde_json::Error| AllocatorError::Decode(e.to_string());
        let probe: VersionProbe = serde_json::from_slice(bytes).map_err(decode)?;
        if probe.version != MODEL_FILE_VERSION {
            return Err(AllocatorError::UnsupportedVersion {
                what: "model file",
                found: probe.version,
                supported: MODEL_FILE_VERSION,
            });
        }
        let data: FileData = serde_json::from_slice(bytes).map_err(decode)?;
        let bank_bytes = serde_json::to_vec(&data.bank).map_err(decode)?;
        let bank = GpBank::from_bytes(&bank_bytes)?;
        Self::new(data.meta, bank)
    }

    /// A predictor for this model (buffers allocated here, once).
    /// Mean training solve time at `horizon` (the time GP's output mean) \[s\].
    pub fn mean_solve_time_s(&self, horizon: u16) -> Option<f64> {
        let key = GpKey {
            horizon: u32::from(horizon),
            output: GpOutput::SolveTime,
        };
        self.bank.get(key).map(|m| m.output_mean())
    }

    pub fn predictor(&self) -> Predictor {
        Predictor {
            horizons: self.meta.horizons.clone(),
            indices: self
                .meta
                .horizons
                .iter()
                .map(|&h| {
                    // Present: checked by `new`.
                    GpOutput::ALL.map(|o| self.bank.index_of(key(h, o)).unwrap_or(usize::MAX))
                })
                .collect(),
            ws: self.bank.workspace(),
            means: vec![0.0; self.bank.len()],
            targets: self.meta.input_targets,
        }
    }
}

/// Per-step prediction of every candidate, without allocation after construction.
#[derive(Debug, Clone)]
pub struct Predictor {
    horizons: Vec<u16>,
    /// Bank indices of (ω_dr, ω_dl, T) per horizon.
    indices: Vec<[usize; 3]>,
    ws: PredictWorkspace,
    means: Vec<f64>,
    /// What the ω GPs of N < N_max predict.
    targets: InputTargets,
}

impl Predictor {
    /// One [`Candidate`] per model horizon, ascending: `u` = the (ω_dr, ω_dl) means, `time_s`
    /// = the T mean clamped to ≥ 0 (a GP mean can dip below 0 where times are near 0).
    /// `out` is cleared and refilled; once its capacity reaches the horizon count, no call
    /// allocates. `model` must be the one this predictor was made from.
    pub fn predict(
        &mut self,
        model: &AllocatorModel,
        features: &[f64],
        out: &mut Vec<Candidate>,
    ) -> Result<(), AllocatorError> {
        if model.meta.horizons != self.horizons || model.bank.len() != self.means.len() {
            return Err(AllocatorError::invalid(
                "predictor",
                "made from a different model",
            ));
        }
        model
            .bank
            .predict_means(features, &mut self.ws, &mut self.means)?;
        out.clear();
        for (&horizon, idx) in self.horizons.iter().zip(&self.indices) {
            let mean = |i: usize| self.means.get(i).copied();
            let (Some(dr), Some(dl), Some(t)) = (mean(idx[0]), mean(idx[1]), mean(idx[2])) else {
                return Err(AllocatorError::invalid(
                    "predictor",
                    "made from a different model",
                ));
            };
            out.push(Candidate::onboard(horizon, [dr, dl], t.max(0.0)));
        }
        // Horizons ascend: the last is N_max.
        let Some((last, rest)) = out.split_last_mut() else {
            return Ok(());
        };
        match self.targets {
            InputTargets::Absolute => {}
            InputTargets::Difference => {
                for c in rest {
                    c.u_radps[0] += last.u_radps[0];
                    c.u_radps[1] += last.u_radps[1];
                }
            }
            InputTargets::SquaredDifference => {
                // A GP mean of squares can dip below 0 where they are near 0.
                for c in rest {
                    c.input_sq_radps2 = Some(c.u_radps.map(|e| e.max(0.0)));
                    c.u_radps = last.u_radps;
                }
                last.input_sq_radps2 = Some([0.0, 0.0]);
            }
        }
        Ok(())
    }
}
