//! The serialized model: versioned JSON of everything but the derived runtime layout.

use serde::{Deserialize, Serialize};

use crate::error::GpError;
use crate::fit::FitStats;
use crate::kernel::Hyperparams;
use crate::points::packed_row;
use crate::scaler::Standardizer;

/// Version written by [`GpModel::to_bytes`]; [`GpModel::from_bytes`] reads only this one.
///
/// [`GpModel::to_bytes`]: crate::GpModel::to_bytes
/// [`GpModel::from_bytes`]: crate::GpModel::from_bytes
pub const MODEL_VERSION: u32 = 1;

/// Which solver produced a model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// [`Solver::Cholesky`](super::config::Solver::Cholesky).
    Cholesky,
    /// [`Solver::Iterative`](super::config::Solver::Iterative).
    Iterative,
    /// [`Solver::Sparse`](super::config::Solver::Sparse).
    Sparse,
}

/// Diagnostics of a fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitReport {
    /// Training points.
    pub n_train: usize,
    /// Hyperparameter search ([`None`] when hyperparameters were given).
    pub hyper_fit: Option<FitStats>,
    /// PCG iterations ([`Solver::Iterative`](super::config::Solver::Iterative) only).
    pub solver_iterations: usize,
    /// Final relative residual `‖y − Kα‖/‖y‖` ([`Solver::Iterative`](super::config::Solver::Iterative)
    /// only).
    pub solver_rel_residual: f64,
    /// Jitter added to the factored matrix (`K` for Cholesky, `K_mm` otherwise).
    pub jitter: f64,
}

/// Factors for the predictive variance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case", tag = "kind")]
pub(super) enum VarianceData {
    /// Packed lower Cholesky factor of `K + σ²I` over the basis points.
    Exact { chol: Vec<f64> },
    /// DTC: inducing points (standardized, row-major) and packed factors `L_m`, `L_A`.
    Dtc {
        inducing: Vec<f64>,
        chol_kmm: Vec<f64>,
        chol_a: Vec<f64>,
    },
}

/// The serialized part of a model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ModelData {
    pub(super) version: u32,
    pub(super) kind: ModelKind,
    pub(super) dim: usize,
    pub(super) input_scaler: Standardizer,
    pub(super) output_mean: f64,
    pub(super) output_std: f64,
    /// Standardized units.
    pub(super) hyperparams: Hyperparams,
    /// Basis points, standardized inputs, row-major `m × dim`.
    pub(super) basis: Vec<f64>,
    /// Weights `w` in standardized units.
    pub(super) weights: Vec<f64>,
    pub(super) variance: Option<VarianceData>,
    pub(super) report: FitReport,
}

#[derive(Deserialize)]
struct VersionProbe {
    version: u32,
}

/// Errors if the bytes carry a version other than [`MODEL_VERSION`].
pub(super) fn check_version(bytes: &[u8]) -> Result<(), GpError> {
    let probe: VersionProbe =
        serde_json::from_slice(bytes).map_err(|e| GpError::Decode(e.to_string()))?;
    check_supported(probe.version)
}

/// Errors if `found` is not [`MODEL_VERSION`].
pub(super) fn check_supported(found: u32) -> Result<(), GpError> {
    if found != MODEL_VERSION {
        return Err(GpError::UnsupportedVersion {
            found,
            supported: MODEL_VERSION,
        });
    }
    Ok(())
}

pub(super) fn validate(data: &ModelData) -> Result<(), GpError> {
    let bad = |m: String| Err(GpError::InvalidModel(m));
    let d = data.dim;
    if d == 0 {
        return bad("dimension 0".into());
    }
    data.input_scaler.validate(d)?;
    data.hyperparams
        .validate(d)
        .map_err(|e| GpError::InvalidModel(e.to_string()))?;
    if !(data.output_mean.is_finite() && data.output_std.is_finite() && data.output_std > 0.0) {
        return bad("output scaler must be finite with positive std".into());
    }
    let m = data.weights.len();
    if m == 0 || m.checked_mul(d) != Some(data.basis.len()) {
        return bad(format!(
            "{} weights and {} basis values for dimension {d}",
            m,
            data.basis.len()
        ));
    }
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !finite(&data.weights) || !finite(&data.basis) {
        return bad("non-finite basis or weights".into());
    }
    let check_chol = |c: &[f64], n: usize, what: &str| -> Result<(), GpError> {
        let len = n.checked_mul(n + 1).map(|v| v / 2);
        if len != Some(c.len()) || !finite(c) || (0..n).any(|i| c[packed_row(i) + i] <= 0.0) {
            Err(GpError::InvalidModel(format!(
                "{what}: not a packed {n}×{n} Cholesky factor"
            )))
        } else {
            Ok(())
        }
    };
    match &data.variance {
        None => {}
        Some(VarianceData::Exact { chol }) => check_chol(chol, m, "chol")?,
        Some(VarianceData::Dtc {
            inducing,
            chol_kmm,
            chol_a,
        }) => {
            let mv = inducing.len() / d;
            if mv == 0 || inducing.len() != mv * d || !finite(inducing) {
                return bad("bad DTC inducing points".into());
            }
            check_chol(chol_kmm, mv, "chol_kmm")?;
            check_chol(chol_a, mv, "chol_a")?;
        }
    }
    Ok(())
}
