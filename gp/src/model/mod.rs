//! A fitted GP: configuration ([`GpConfig`]), fitting, allocation-free prediction
//! ([`PredictWorkspace`]), versioned serialization ([`MODEL_VERSION`]).
//!
//! Every model predicts `μ(x) = μ_y + s_y Σ_j w_j σ_f² exp(−½‖q − z_j‖²)` with `q` the
//! standardized input divided by the length scales and `z_j` its "basis" points:
//! - [`Solver::Cholesky`]: basis = all `n` training points, `w = (K + σ²I)⁻¹ y` by a dense
//!   Cholesky; exact variance `σ_f² − ‖L⁻¹k‖²`.
//! - [`Solver::Iterative`]: basis = all `n` points, `w = (K + σ²I)⁻¹ y` by Nyström-
//!   preconditioned CG (fitrgp's `'PredictMethod' 'bcd'` role: exact weights without an
//!   `n³` factorization); variance, if kept, is the DTC variance of the preconditioner's
//!   inducing points (an approximation).
//! - [`Solver::Sparse`]: basis = `m` inducing points, DTC weights; DTC variance.
//!
//! Hyperparameters always come from [`crate::fit`] on a seeded subset.

mod config;
mod fitted;
mod format;
mod predict;
mod train;

pub use config::{GpConfig, Solver};
pub use fitted::GpModel;
pub(crate) use format::ModelData;
pub use format::{FitReport, MODEL_VERSION, ModelKind};
pub use predict::{PredictWorkspace, Prediction};
