//! The GP bank of 7.1.1.3 from a dataset: per horizon N, three GPs on the training samples'
//! inputs (a [`FeatureSet`]), predicting ω_dr, ω_dl and the solve time T.
//!
//! Each horizon has its own inputs (its own samples), so the bank is fitted as one
//! [`GpBank::fit`] per horizon (its 3 outputs share the inputs) and the pieces merged with
//! [`GpBank::new`]. Model seeds come from `cfg.seed` and the key inside [`GpBank::fit`], so the
//! bank does not depend on `workers` or on how horizons are grouped.

use std::sync::atomic::{AtomicUsize, Ordering};

use atoc_gp::{FitReport, GpBank, GpConfig, GpKey, GpOutput, Hyperparams, ModelKind};
use atoc_nmpc::Clock;
use serde::{Deserialize, Serialize};

use crate::dataset::{Dataset, Sample, Split};
use crate::error::AllocatorError;
use crate::features::FeatureSet;

/// The three targets of a sample, in [`GpOutput::ALL`] order.
pub fn targets_of(s: &Sample) -> [f64; 3] {
    [s.omega_dr_radps, s.omega_dl_radps, s.solve_time_s]
}

/// What one fitted GP looks like, for a report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitSummary {
    /// Training points of the weight solve.
    pub n_train: usize,
    pub kind: ModelKind,
    /// Points a mean prediction sums over (inducing points for the sparse solver).
    pub basis_len: usize,
    /// Length scales in feature units (FEATURE_NAMES order), σ_f and σ_n in output units.
    pub hyperparams: Hyperparams,
    /// σ_n² in output units: the floor of the validation MSE if the model is right.
    pub noise_variance: f64,
    /// Training target mean and standard deviation (the standardization).
    pub output_mean: f64,
    pub output_std: f64,
    /// The GP crate's diagnostics (hyperparameter search, solver, jitter).
    pub report: FitReport,
    /// Wall time of this model's fit; 0 with [`atoc_nmpc::NoClock`] \[s\].
    pub fit_wall_s: f64,
}

/// The fitted bank and how the fit went.
#[derive(Debug, Clone)]
pub struct FitOutcome {
    pub bank: GpBank,
    /// Wall time of the whole fit, per the clock given; 0 with [`atoc_nmpc::NoClock`] \[s\].
    pub fit_wall_s: f64,
    /// Every model of the bank, in bank order.
    pub per_model: Vec<(GpKey, FitSummary)>,
}

/// The training set of one horizon and split: row-major `n × set.dim()` inputs and the three
/// targets (ω_dr, ω_dl, T), in dataset order.
pub fn training_matrix(
    ds: &Dataset,
    set: FeatureSet,
    horizon: u16,
    split: Split,
) -> (Vec<f64>, [Vec<f64>; 3]) {
    let mut x = Vec::new();
    let mut y: [Vec<f64>; 3] = Default::default();
    for s in ds.select(horizon, split) {
        x.extend_from_slice(s.input(set).as_slice());
        for (col, v) in y.iter_mut().zip(targets_of(s)) {
            col.push(v);
        }
    }
    (x, y)
}

/// One GP of the bank (its seed derives from its key, so the order of jobs does not matter)
/// and the wall time it took.
fn fit_one(
    x: &[f64],
    dim: usize,
    key: GpKey,
    y: &[f64],
    cfg: &GpConfig,
    clock: &(dyn Clock + Sync),
) -> Result<(GpBank, f64), AllocatorError> {
    let horizon = key.horizon as u16;
    if y.is_empty() {
        return Err(AllocatorError::Empty(format!(
            "training samples for N={horizon}"
        )));
    }
    let t0 = clock.now_s();
    let bank = GpBank::fit(x, dim, &[(key, y)], cfg, 1)
        .map_err(|source| AllocatorError::Fit { horizon, source })?;
    Ok((bank, clock.now_s() - t0))
}

/// Fits the bank on the dataset's training samples with the inputs of `set`: 3 GPs for every
/// horizon present, as independent jobs on `workers` threads (so 12 jobs keep 2 cores busy
/// to the end). `clock` only measures (the fit itself reads no time).
pub fn fit_bank(
    ds: &Dataset,
    set: FeatureSet,
    cfg: &GpConfig,
    workers: usize,
    clock: &(dyn Clock + Sync),
) -> Result<FitOutcome, AllocatorError> {
    let horizons = ds.horizons();
    if horizons.is_empty() {
        return Err(AllocatorError::Empty("samples".into()));
    }
    let t0 = clock.now_s();
    let data: Vec<(Vec<f64>, [Vec<f64>; 3])> = horizons
        .iter()
        .map(|&h| training_matrix(ds, set, h, Split::Train))
        .collect();
    let jobs: Vec<(usize, usize)> = (0..horizons.len())
        .flat_map(|h| (0..GpOutput::ALL.len()).map(move |o| (h, o)))
        .collect();
    let workers = workers.clamp(1, jobs.len());
    let next = AtomicUsize::new(0);
    let job = || {
        let mut done = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(&(h, o)) = jobs.get(i) else {
                break done;
            };
            let key = GpKey {
                horizon: u32::from(horizons[h]),
                output: GpOutput::ALL[o],
            };
            let (x, y) = &data[h];
            done.push((i, fit_one(x, set.dim(), key, &y[o], cfg, clock)));
        }
    };
    let mut pieces: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (1..workers).map(|_| s.spawn(job)).collect();
        let mut all = job();
        for h in handles {
            match h.join() {
                Ok(v) => all.extend(v),
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
        all
    });
    pieces.sort_by_key(|(i, _)| *i);

    let mut entries = Vec::with_capacity(horizons.len() * GpOutput::ALL.len());
    let mut wall_by_key = Vec::with_capacity(entries.capacity());
    for (_, piece) in pieces {
        let (bank, wall_s) = piece?;
        for (k, m) in bank.keys().iter().zip(bank.models()) {
            entries.push((*k, m.clone()));
            wall_by_key.push((*k, wall_s));
        }
    }
    let bank = GpBank::new(entries)?;
    wall_by_key.sort_by_key(|(k, _)| *k);
    let per_model = bank
        .keys()
        .iter()
        .zip(bank.models())
        .zip(&wall_by_key)
        .map(|((k, m), (_, wall_s))| {
            let summary = FitSummary {
                n_train: m.report().n_train,
                kind: m.kind(),
                basis_len: m.basis_len(),
                hyperparams: m.hyperparams_original_units(),
                noise_variance: m.noise_variance(),
                output_mean: m.output_mean(),
                output_std: m.output_std(),
                report: m.report().clone(),
                fit_wall_s: *wall_s,
            };
            (*k, summary)
        })
        .collect();
    Ok(FitOutcome {
        bank,
        fit_wall_s: clock.now_s() - t0,
        per_model,
    })
}
