//! Gaussian-process regression for the compute allocator (thesis 7.1.1.1, 7.2.1).
//!
//! Model (fitrgp with `'KernelFunction' 'ardsquaredexponential'`, `'BasisFunction' 'none'`):
//! `y = f(x) + ε`, `f ~ GP(0, k)`, `ε ~ N(0, σ_n²)`, on standardized inputs and target, with
//! the ARD squared-exponential kernel `k(x, x') = σ_f² exp(−½ Σ_k (x_k − x'_k)²/l_k²)`
//! (7.1.7 with one length scale per input). The posterior (7.1.5) is
//! `μ(x*) = k*ᵀ (K + σ_n² I)⁻¹ y`, `σ²(x*) = σ_f² − k*ᵀ (K + σ_n² I)⁻¹ k*`.
//!
//! Fitting, as fitrgp does for large `n` (`'FitMethod' 'sd'`, `'PredictMethod' 'bcd'`):
//! 1. hyperparameters maximize the exact log marginal likelihood on a seeded random subset
//!    (2000 points by default): analytic gradient, L-BFGS on log parameters, a noise floor,
//!    jitter on Cholesky failure, seeded restarts ([`fit`](mod@fit));
//! 2. the weights over all `n` points come from one of three [`Solver`]s: dense Cholesky,
//!    preconditioned conjugate gradients (exact weights, no `n³` work), or a sparse DTC
//!    model with `m` inducing points ([`model`]).
//!
//! The default solver is the sparse model with 2000 inducing points: on synthetic data of the
//! thesis's size it is the one that meets both budgets (12 fits ≤ 120 s, 12 means ≤ 200 µs)
//! at near-exact accuracy; see [`Solver`]'s default and `examples/scale.rs`.
//!
//! Prediction is allocation-free ([`PredictWorkspace`]) and vectorized ([`simd`]).
//! [`GpBank`] holds the 12 GPs keyed by (horizon, output) and predicts all means at once.
//! No I/O and no clock: bytes in, bytes out ([`GpModel::to_bytes`], [`GpBank::to_bytes`]).

mod bank;
mod dtc;
mod error;
pub mod fit;
mod inducing;
mod kernel;
mod lbfgs;
mod lml;
pub mod model;
mod pcg;
mod points;
mod rng;
mod scaler;
pub mod simd;

pub use bank::{BANK_VERSION, GpBank, GpKey, GpOutput};
pub use error::GpError;
pub use fit::{FitConfig, FitStats, log_marginal_likelihood};
pub use inducing::InducingSelection;
pub use kernel::Hyperparams;
pub use model::{
    FitReport, GpConfig, GpModel, MODEL_VERSION, ModelKind, PredictWorkspace, Prediction, Solver,
};
pub use scaler::Standardizer;
