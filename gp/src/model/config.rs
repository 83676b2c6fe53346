//! How a model is fitted: the hyperparameter search and the weight solver.

use serde::{Deserialize, Serialize};

use crate::error::GpError;
use crate::fit::FitConfig;
use crate::inducing::InducingSelection;

/// How the weights over all training points are obtained after the hyperparameter fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case", tag = "kind")]
pub enum Solver {
    /// Dense Cholesky of the `n × n` kernel matrix: exact, `O(n³)` time, `O(n²)` memory.
    Cholesky,
    /// Exact weights by preconditioned conjugate gradients, `O(n²)` per iteration, no
    /// `n × n` matrix stored.
    Iterative {
        /// Inducing points of the Nyström preconditioner.
        inducing: usize,
        /// Their selection.
        selection: InducingSelection,
        /// Stop at `‖y − Kα‖ ≤ rel_tol·‖y‖`.
        rel_tol: f64,
        /// Iteration limit.
        max_iter: usize,
    },
    /// Deterministic training conditional (DTC/SoR mean) with `inducing` points.
    Sparse {
        /// Number of inducing points `m`.
        inducing: usize,
        /// Their selection.
        selection: InducingSelection,
    },
}

impl Default for Solver {
    /// Sparse DTC with 2000 k-means inducing points. Measured by `examples/scale.rs`
    /// (n = 12024, d = 6, 12 GPs, 2 cores): it is the mode that meets both budgets, fitting
    /// all 12 GPs in ≈ 42 s of CPU per core and predicting 12 means in ≈ 40 µs, with test MSE
    /// equal to the exact solve on smooth targets and ≤ 1.2× (worst 1.6×) of it on the roughest.
    /// [`Solver::Iterative`] gives the exact weights (fitrgp's behaviour) at ≈ 250–340 µs
    /// for 12 means.
    fn default() -> Self {
        Solver::Sparse {
            inducing: 2000,
            selection: InducingSelection::default(),
        }
    }
}

/// Everything that defines how a model is fitted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GpConfig {
    /// Hyperparameter search.
    pub fit: FitConfig,
    /// Weight solve over all points.
    pub solver: Solver,
    /// Keep the factors predictive variances need. Off by default: the allocator needs only
    /// means, and the factors cost `O(m²)` storage (DTC, ~20 MB of JSON at `m = 1000`) or
    /// `O(n²)` ([`Solver::Cholesky`]).
    pub variance: bool,
    /// Standardize inputs and target (the prior mean is then the training mean).
    pub standardize: bool,
    /// Seed of every random choice (fit subset, restarts, inducing points).
    pub seed: u64,
}

impl Default for GpConfig {
    fn default() -> Self {
        Self {
            fit: FitConfig::default(),
            solver: Solver::default(),
            variance: false,
            standardize: true,
            seed: 0,
        }
    }
}

impl GpConfig {
    pub(super) fn validate(&self) -> Result<(), GpError> {
        self.fit.validate()?;
        match self.solver {
            Solver::Cholesky => Ok(()),
            Solver::Iterative {
                inducing,
                rel_tol,
                max_iter,
                ..
            } => {
                if inducing == 0 || max_iter == 0 || !(rel_tol > 0.0 && rel_tol < 1.0) {
                    Err(GpError::InvalidConfig(
                        "iterative solver needs inducing ≥ 1, max_iter ≥ 1, 0 < rel_tol < 1".into(),
                    ))
                } else {
                    Ok(())
                }
            }
            Solver::Sparse { inducing, .. } => {
                if inducing == 0 {
                    Err(GpError::InvalidConfig(
                        "sparse solver needs inducing ≥ 1".into(),
                    ))
                } else {
                    Ok(())
                }
            }
        }
    }
}
