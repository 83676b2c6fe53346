//! The allocator's GPs (thesis 7.1.1.3): one per (horizon N, output), 4 × 3 = 12 in the
//! thesis, all on the same features, with a batched prediction of every mean.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::{Deserialize, Serialize};

use crate::error::{GpError, check_finite, check_len, check_training};
use crate::model::{GpConfig, GpModel, ModelData, PredictWorkspace};

/// What a GP of the bank predicts (thesis Fig. 7.7–7.10).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GpOutput {
    /// First right-wheel speed command `ω_dr` of the solution, rad/s.
    WheelSpeedRight,
    /// First left-wheel speed command `ω_dl`, rad/s.
    WheelSpeedLeft,
    /// Solve time `T`, s.
    SolveTime,
}

impl GpOutput {
    /// All outputs, in bank order.
    pub const ALL: [GpOutput; 3] = [
        GpOutput::WheelSpeedRight,
        GpOutput::WheelSpeedLeft,
        GpOutput::SolveTime,
    ];

    fn index(self) -> u64 {
        match self {
            GpOutput::WheelSpeedRight => 0,
            GpOutput::WheelSpeedLeft => 1,
            GpOutput::SolveTime => 2,
        }
    }
}

/// Bank key: NMPC horizon (steps) and output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GpKey {
    /// Horizon `N` in steps.
    pub horizon: u32,
    /// Predicted output.
    pub output: GpOutput,
}

impl std::fmt::Display for GpKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "N={} {:?}", self.horizon, self.output)
    }
}

/// Version of the serialized bank (its models carry [`crate::MODEL_VERSION`] too).
pub const BANK_VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BankEntry {
    key: GpKey,
    model: ModelData,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BankData {
    version: u32,
    entries: Vec<BankEntry>,
}

/// GPs keyed by [`GpKey`], sorted by key, all with the same input dimension.
#[derive(Clone, Debug)]
pub struct GpBank {
    keys: Vec<GpKey>,
    models: Vec<GpModel>,
    dim: usize,
}

/// Seed of one key's model, independent of the order keys are fitted in.
fn key_seed(seed: u64, key: GpKey) -> u64 {
    // SplitMix64 finalizer over the key.
    let mut z = seed ^ ((key.horizon as u64) << 8 | key.output.index());
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl GpBank {
    /// A bank from fitted models; keys must be distinct and dimensions equal.
    pub fn new(mut entries: Vec<(GpKey, GpModel)>) -> Result<Self, GpError> {
        if entries.is_empty() {
            return Err(GpError::Empty("bank without models"));
        }
        entries.sort_by_key(|(k, _)| *k);
        if entries.windows(2).any(|w| w[0].0 == w[1].0) {
            return Err(GpError::InvalidConfig("duplicate key in bank".into()));
        }
        let dim = entries[0].1.dim();
        for (_, m) in &entries {
            check_len("model dimension", dim, m.dim())?;
        }
        let (keys, models) = entries.into_iter().unzip();
        Ok(Self { keys, models, dim })
    }

    /// Fits one model per `(key, targets)` on the shared inputs `x` (row-major, `dim`
    /// columns), `workers` models at a time on scoped threads. Each model's seed is derived
    /// from `cfg.seed` and its key, so results do not depend on `workers`.
    pub fn fit(
        x: &[f64],
        dim: usize,
        targets: &[(GpKey, &[f64])],
        cfg: &GpConfig,
        workers: usize,
    ) -> Result<Self, GpError> {
        if targets.is_empty() {
            return Err(GpError::Empty("no targets"));
        }
        for (_, y) in targets {
            check_training(x, dim, y)?;
        }
        let workers = workers.clamp(1, targets.len());
        let next = AtomicUsize::new(0);
        let results: Mutex<Vec<Option<Result<GpModel, GpError>>>> =
            Mutex::new((0..targets.len()).map(|_| None).collect());
        let job = || {
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= targets.len() {
                    break;
                }
                let (key, y) = targets[i];
                let mut c = cfg.clone();
                c.seed = key_seed(cfg.seed, key);
                let r = GpModel::fit(x, dim, y, &c);
                results.lock().expect("no panics while holding the lock")[i] = Some(r);
            }
        };
        std::thread::scope(|s| {
            for _ in 1..workers {
                s.spawn(job);
            }
            job();
        });
        let results = results
            .into_inner()
            .expect("no panics while holding the lock");
        let mut entries = Vec::with_capacity(targets.len());
        for ((key, _), r) in targets.iter().zip(results) {
            let model = r.expect("every job ran")?;
            entries.push((*key, model));
        }
        Self::new(entries)
    }

    /// Number of models.
    pub fn len(&self) -> usize {
        self.models.len()
    }

    /// Always false (a bank holds at least one model).
    pub fn is_empty(&self) -> bool {
        self.models.is_empty()
    }

    /// Input dimension shared by all models.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Keys in bank order (sorted): the order of [`Self::predict_means`]'s output.
    pub fn keys(&self) -> &[GpKey] {
        &self.keys
    }

    /// Models in bank order.
    pub fn models(&self) -> &[GpModel] {
        &self.models
    }

    /// The model for `key`.
    pub fn get(&self, key: GpKey) -> Option<&GpModel> {
        self.keys.binary_search(&key).ok().map(|i| &self.models[i])
    }

    /// Position of `key` in bank order.
    pub fn index_of(&self, key: GpKey) -> Option<usize> {
        self.keys.binary_search(&key).ok()
    }

    /// A workspace sized for every model of the bank.
    pub fn workspace(&self) -> PredictWorkspace {
        let mut ws = PredictWorkspace::new();
        for m in &self.models {
            ws.reserve(m);
        }
        ws
    }

    /// Every model's mean at `x`, into `out` (length [`Self::len`], bank order).
    pub fn predict_means(
        &self,
        x: &[f64],
        ws: &mut PredictWorkspace,
        out: &mut [f64],
    ) -> Result<(), GpError> {
        check_len("output slice", self.len(), out.len())?;
        check_len("query", self.dim, x.len())?;
        check_finite("query", x)?;
        for (o, m) in out.iter_mut().zip(&self.models) {
            *o = m.predict_mean(x, ws)?;
        }
        Ok(())
    }

    /// Serializes the bank (JSON, versioned).
    pub fn to_bytes(&self) -> Vec<u8> {
        #[derive(Serialize)]
        struct EntryRef<'a> {
            key: GpKey,
            model: &'a ModelData,
        }
        #[derive(Serialize)]
        struct DataRef<'a> {
            version: u32,
            entries: Vec<EntryRef<'a>>,
        }
        let data = DataRef {
            version: BANK_VERSION,
            entries: self
                .keys
                .iter()
                .zip(&self.models)
                .map(|(k, m)| EntryRef {
                    key: *k,
                    model: m.data(),
                })
                .collect(),
        };
        serde_json::to_vec(&data).expect("bank serializes")
    }

    /// Reads bytes from [`Self::to_bytes`]; unknown bank or model versions are typed errors.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, GpError> {
        #[derive(Deserialize)]
        struct Probe {
            version: u32,
        }
        let probe: Probe =
            serde_json::from_slice(bytes).map_err(|e| GpError::Decode(e.to_string()))?;
        if probe.version != BANK_VERSION {
            return Err(GpError::UnsupportedVersion {
                found: probe.version,
                supported: BANK_VERSION,
            });
        }
        let data: BankData =
            serde_json::from_slice(bytes).map_err(|e| GpError::Decode(e.to_string()))?;
        let entries = data
            .entries
            .into_iter()
            .map(|e| Ok((e.key, GpModel::from_data(e.model)?)))
            .collect::<Result<Vec<_>, GpError>>()?;
        Self::new(entries)
    }
}
