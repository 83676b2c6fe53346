//! A fitted GP: configuration, fitting, allocation-free prediction, versioned serialization.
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

use serde::{Deserialize, Serialize};

use crate::dtc::{Nystrom, cholesky_jitter, kernel_square};
use crate::error::{GpError, check_finite, check_len};
use crate::fit::{FitConfig, FitStats, fit_hyperparams};
use crate::inducing::{InducingSelection, select};
use crate::kernel::Hyperparams;
use crate::pcg::{KernelOperator, solve};
use crate::points::{forward_solve_packed, pack_lower, packed_row, soa_scaled_all};
use crate::rng::{rng, stream};
use crate::scaler::Standardizer;
use crate::simd::{self, Isa};

/// Version written by [`GpModel::to_bytes`]; [`GpModel::from_bytes`] reads only this one.
pub const MODEL_VERSION: u32 = 1;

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
    fn validate(&self) -> Result<(), GpError> {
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

/// Which solver produced a model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// [`Solver::Cholesky`].
    Cholesky,
    /// [`Solver::Iterative`].
    Iterative,
    /// [`Solver::Sparse`].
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
    /// PCG iterations ([`Solver::Iterative`] only).
    pub solver_iterations: usize,
    /// Final relative residual `‖y − Kα‖/‖y‖` ([`Solver::Iterative`] only).
    pub solver_rel_residual: f64,
    /// Jitter added to the factored matrix (`K` for Cholesky, `K_mm` otherwise).
    pub jitter: f64,
}

/// Factors for the predictive variance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case", tag = "kind")]
enum VarianceData {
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
    version: u32,
    kind: ModelKind,
    dim: usize,
    input_scaler: Standardizer,
    output_mean: f64,
    output_std: f64,
    /// Standardized units.
    hyperparams: Hyperparams,
    /// Basis points, standardized inputs, row-major `m × dim`.
    basis: Vec<f64>,
    /// Weights `w` in standardized units.
    weights: Vec<f64>,
    variance: Option<VarianceData>,
    report: FitReport,
}

#[derive(Deserialize)]
struct VersionProbe {
    version: u32,
}

/// Derived, not serialized: SoA scaled points and folded weights.
#[derive(Clone, Debug)]
struct Runtime {
    isa: Isa,
    inv_l: Vec<f64>,
    m: usize,
    z: Vec<f64>,
    /// `−½‖z_j‖²` of the basis points (for [`simd::kernel_dot_norm`]).
    c: Vec<f64>,
    /// `s_y σ_f² w`.
    w: Vec<f64>,
    /// DTC inducing points (SoA, scaled), their `−½‖z‖²` and count.
    z_var: Vec<f64>,
    c_var: Vec<f64>,
    m_var: usize,
}

/// A fitted Gaussian process for one scalar output.
#[derive(Clone, Debug)]
pub struct GpModel {
    data: ModelData,
    rt: Runtime,
}

/// Mean and latent variance of a prediction, in output units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// Predictive mean.
    pub mean: f64,
    /// Variance of the latent function (add [`GpModel::noise_variance`] for an observation).
    pub variance: f64,
}

/// Buffers for prediction, grown on first use and then reused (no allocation per call).
#[derive(Clone, Debug, Default)]
pub struct PredictWorkspace {
    q: Vec<f64>,
    k: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
}

impl PredictWorkspace {
    /// Empty workspace; it grows to the largest model it is used with.
    pub fn new() -> Self {
        Self::default()
    }

    /// Workspace already sized for `model` (no allocation on any later call with it).
    pub fn for_model(model: &GpModel) -> Self {
        let mut ws = Self::new();
        ws.reserve(model);
        ws
    }

    pub(crate) fn reserve(&mut self, model: &GpModel) {
        let grow = |v: &mut Vec<f64>, n: usize| {
            if v.len() < n {
                v.resize(n, 0.0);
            }
        };
        grow(&mut self.q, model.data.dim);
        if model.data.variance.is_some() {
            let m = model.rt.m.max(model.rt.m_var);
            grow(&mut self.k, m);
            grow(&mut self.u, m);
            grow(&mut self.v, m);
        }
    }
}

/// Validates a training set: row-major `x` with `dim` columns, one target per row.
pub(crate) fn check_training(x: &[f64], dim: usize, y: &[f64]) -> Result<(), GpError> {
    if dim == 0 {
        return Err(GpError::Empty("input dimension is 0"));
    }
    if y.is_empty() {
        return Err(GpError::Empty("no training points"));
    }
    let expected = y.len().checked_mul(dim).ok_or(GpError::DimensionMismatch {
        what: "x (rows × dim)",
        expected: usize::MAX,
        got: x.len(),
    })?;
    check_len("x (rows × dim)", expected, x.len())?;
    check_finite("x", x)?;
    check_finite("y", y)?;
    Ok(())
}

fn rows_to_soa_scaled(rows: &[f64], d: usize, inv_l: &[f64]) -> Vec<f64> {
    soa_scaled_all(rows, d, inv_l)
}

fn soa_to_rows_unscaled(z: &[f64], m: usize, d: usize, inv_l: &[f64]) -> Vec<f64> {
    let mut rows = vec![0.0; m * d];
    for j in 0..m {
        for k in 0..d {
            rows[j * d + k] = z[k * m + j] / inv_l[k];
        }
    }
    rows
}

impl GpModel {
    /// Fits hyperparameters and weights to row-major `x` (`dim` columns) and targets `y`.
    pub fn fit(x: &[f64], dim: usize, y: &[f64], cfg: &GpConfig) -> Result<Self, GpError> {
        check_training(x, dim, y)?;
        cfg.validate()?;
        let (scaler, ym, ys, xs, yst) = standardize(x, dim, y, cfg.standardize);
        let (hyper, stats) = fit_hyperparams(&xs, dim, &yst, &cfg.fit, cfg.seed)?;
        build(scaler, ym, ys, &xs, dim, &yst, hyper, Some(stats), cfg)
    }

    /// Weights for given hyperparameters (in standardized units if `cfg.standardize`,
    /// else in the data's units); no hyperparameter search.
    pub fn fit_with_hyperparams(
        x: &[f64],
        dim: usize,
        y: &[f64],
        hyper: &Hyperparams,
        cfg: &GpConfig,
    ) -> Result<Self, GpError> {
        check_training(x, dim, y)?;
        cfg.validate()?;
        hyper.validate(dim)?;
        let (scaler, ym, ys, xs, yst) = standardize(x, dim, y, cfg.standardize);
        build(scaler, ym, ys, &xs, dim, &yst, hyper.clone(), None, cfg)
    }

    /// Input dimension.
    pub fn dim(&self) -> usize {
        self.data.dim
    }

    /// Solver that produced the model.
    pub fn kind(&self) -> ModelKind {
        self.data.kind
    }

    /// Number of basis points a mean prediction sums over.
    pub fn basis_len(&self) -> usize {
        self.rt.m
    }

    /// Hyperparameters in standardized units.
    pub fn hyperparams(&self) -> &Hyperparams {
        &self.data.hyperparams
    }

    /// Hyperparameters in the data's units (`l_k·s_k`, `σ_f·s_y`, `σ_n·s_y`).
    pub fn hyperparams_original_units(&self) -> Hyperparams {
        let h = &self.data.hyperparams;
        Hyperparams {
            length_scales: h
                .length_scales
                .iter()
                .zip(&self.data.input_scaler.std)
                .map(|(l, s)| l * s)
                .collect(),
            signal_std: h.signal_std * self.data.output_std,
            noise_std: h.noise_std * self.data.output_std,
        }
    }

    /// Input standardization.
    pub fn input_scaler(&self) -> &Standardizer {
        &self.data.input_scaler
    }

    /// Training target mean (the prior mean, returned far from the data).
    pub fn output_mean(&self) -> f64 {
        self.data.output_mean
    }

    /// Training target scale.
    pub fn output_std(&self) -> f64 {
        self.data.output_std
    }

    /// Prior variance of the latent function, output units (`σ_f² s_y²`).
    pub fn prior_variance(&self) -> f64 {
        (self.data.hyperparams.signal_std * self.data.output_std).powi(2)
    }

    /// Observation noise variance, output units (`σ_n² s_y²`).
    pub fn noise_variance(&self) -> f64 {
        (self.data.hyperparams.noise_std * self.data.output_std).powi(2)
    }

    /// Whether [`Self::predict`] can give a variance.
    pub fn has_variance(&self) -> bool {
        self.data.variance.is_some()
    }

    /// Fit diagnostics.
    pub fn report(&self) -> &FitReport {
        &self.data.report
    }

    /// Scaled query into `ws.q`; returns `s = −½‖q‖²`, or `None` when the query is so far
    /// out that `‖q‖²` overflows (every kernel value is then 0: the prior).
    #[inline]
    fn query(&self, x: &[f64], ws: &mut PredictWorkspace) -> Result<Option<f64>, GpError> {
        let d = self.data.dim;
        check_len("query", d, x.len())?;
        check_finite("query", x)?;
        if ws.q.len() < d {
            ws.q.resize(d, 0.0);
        }
        let q = &mut ws.q[..d];
        self.data.input_scaler.apply(x, q);
        let mut s = 0.0;
        for (qk, l) in q.iter_mut().zip(&self.rt.inv_l) {
            *qk *= l;
            s -= 0.5 * *qk * *qk;
        }
        Ok(s.is_finite().then_some(s))
    }

    /// Predictive mean at `x` (length [`Self::dim`]).
    pub fn predict_mean(&self, x: &[f64], ws: &mut PredictWorkspace) -> Result<f64, GpError> {
        let Some(s) = self.query(x, ws)? else {
            return Ok(self.data.output_mean);
        };
        let sum = simd::kernel_dot_norm(
            self.rt.isa,
            &ws.q[..self.data.dim],
            s,
            &self.rt.z,
            &self.rt.c,
            self.rt.m,
            &self.rt.w,
        );
        Ok(self.data.output_mean + sum)
    }

    /// Predictive mean and latent variance at `x`.
    pub fn predict(&self, x: &[f64], ws: &mut PredictWorkspace) -> Result<Prediction, GpError> {
        let Some(var) = &self.data.variance else {
            return Err(GpError::VarianceUnavailable(
                "fitted with `variance: false`",
            ));
        };
        let s = self.query(x, ws)?;
        ws.reserve(self);
        let Some(s) = s else {
            return Ok(Prediction {
                mean: self.data.output_mean,
                variance: self.prior_variance(),
            });
        };
        let d = self.data.dim;
        let isa = self.rt.isa;
        let h = &self.data.hyperparams;
        let sf2 = h.signal_std * h.signal_std;
        let q = &ws.q[..d];
        let m = self.rt.m;
        let k = &mut ws.k[..m];
        simd::kernel_row_norm(isa, q, s, &self.rt.z, &self.rt.c, m, 0, k);
        let mean = self.data.output_mean + simd::dot(isa, k, &self.rt.w);
        let var_std = match var {
            VarianceData::Exact { chol } => {
                let u = &mut ws.u[..m];
                for (ui, ki) in u.iter_mut().zip(k.iter()) {
                    *ui = sf2 * ki;
                }
                forward_solve_packed(isa, chol, u);
                sf2 - simd::dot(isa, u, u)
            }
            VarianceData::Dtc {
                chol_kmm, chol_a, ..
            } => {
                let mv = self.rt.m_var;
                let u = &mut ws.u[..mv];
                simd::kernel_row_norm(isa, q, s, &self.rt.z_var, &self.rt.c_var, mv, 0, u);
                u.iter_mut().for_each(|v| *v *= sf2);
                forward_solve_packed(isa, chol_kmm, u);
                let v = &mut ws.v[..mv];
                v.copy_from_slice(u);
                forward_solve_packed(isa, chol_a, v);
                let noise2 = h.noise_std * h.noise_std;
                sf2 - simd::dot(isa, u, u) + noise2 * simd::dot(isa, v, v)
            }
        };
        let variance = var_std.max(0.0) * self.data.output_std * self.data.output_std;
        Ok(Prediction { mean, variance })
    }

    /// Serializes the model (JSON, with its version).
    pub fn to_bytes(&self) -> Vec<u8> {
        serde_json::to_vec(&self.data).expect("model data serializes")
    }

    /// Reads bytes from [`Self::to_bytes`]: a version other than [`MODEL_VERSION`] or an
    /// inconsistent model is a typed error.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, GpError> {
        check_version(bytes)?;
        let data: ModelData =
            serde_json::from_slice(bytes).map_err(|e| GpError::Decode(e.to_string()))?;
        Self::from_data(data)
    }

    pub(crate) fn data(&self) -> &ModelData {
        &self.data
    }

    pub(crate) fn from_data(data: ModelData) -> Result<Self, GpError> {
        if data.version != MODEL_VERSION {
            return Err(GpError::UnsupportedVersion {
                found: data.version,
                supported: MODEL_VERSION,
            });
        }
        validate(&data)?;
        let d = data.dim;
        let inv_l = data.hyperparams.inverse_length_scales();
        let m = data.weights.len();
        let z = rows_to_soa_scaled(&data.basis, d, &inv_l);
        let h = &data.hyperparams;
        let fold = h.signal_std * h.signal_std * data.output_std;
        let w = data.weights.iter().map(|w| w * fold).collect();
        let (z_var, m_var) = match &data.variance {
            Some(VarianceData::Dtc { inducing, .. }) => {
                (rows_to_soa_scaled(inducing, d, &inv_l), inducing.len() / d)
            }
            _ => (Vec::new(), 0),
        };
        let rt = Runtime {
            isa: Isa::detect(),
            inv_l,
            m,
            c: simd::half_sq_norms(&z, m, d),
            z,
            w,
            c_var: simd::half_sq_norms(&z_var, m_var, d),
            z_var,
            m_var,
        };
        Ok(Self { data, rt })
    }
}

/// Errors if the bytes carry a version other than [`MODEL_VERSION`].
pub(crate) fn check_version(bytes: &[u8]) -> Result<(), GpError> {
    let probe: VersionProbe =
        serde_json::from_slice(bytes).map_err(|e| GpError::Decode(e.to_string()))?;
    if probe.version != MODEL_VERSION {
        return Err(GpError::UnsupportedVersion {
            found: probe.version,
            supported: MODEL_VERSION,
        });
    }
    Ok(())
}

fn validate(data: &ModelData) -> Result<(), GpError> {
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

type Standardized = (Standardizer, f64, f64, Vec<f64>, Vec<f64>);

fn standardize(x: &[f64], d: usize, y: &[f64], on: bool) -> Standardized {
    let n = y.len();
    if !on {
        let s = Standardizer {
            mean: vec![0.0; d],
            std: vec![1.0; d],
        };
        return (s, 0.0, 1.0, x.to_vec(), y.to_vec());
    }
    let s = Standardizer::fit(x, d);
    let mut xs = vec![0.0; x.len()];
    for (o, r) in xs.chunks_exact_mut(d).zip(x.chunks_exact(d)) {
        s.apply(r, o);
    }
    let ym = y.iter().sum::<f64>() / n as f64;
    let var = y.iter().map(|v| (v - ym).powi(2)).sum::<f64>() / n as f64;
    let scale = y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let ys = if var.sqrt() > 1e-12 * scale.max(f64::MIN_POSITIVE) {
        var.sqrt()
    } else {
        1.0
    };
    let yst = y.iter().map(|v| (v - ym) / ys).collect();
    (s, ym, ys, xs, yst)
}

#[allow(clippy::too_many_arguments)]
fn build(
    scaler: Standardizer,
    ym: f64,
    ys: f64,
    xs: &[f64],
    d: usize,
    y: &[f64],
    hyper: Hyperparams,
    stats: Option<FitStats>,
    cfg: &GpConfig,
) -> Result<GpModel, GpError> {
    let n = y.len();
    let isa = Isa::detect();
    let par = cfg.fit.par();
    let inv_l = hyper.inverse_length_scales();
    let z = rows_to_soa_scaled(xs, d, &inv_l);
    let sf2 = hyper.signal_std * hyper.signal_std;
    let noise2 = hyper.noise_std * hyper.noise_std;
    let mut report = FitReport {
        n_train: n,
        hyper_fit: stats,
        solver_iterations: 0,
        solver_rel_residual: 0.0,
        jitter: 0.0,
    };
    let dtc_variance = |ny: &Nystrom, zi: &[f64], m: usize| VarianceData::Dtc {
        inducing: soa_to_rows_unscaled(zi, m, d, &inv_l),
        chol_kmm: pack_lower(ny.l_m.as_ref()),
        chol_a: pack_lower(ny.l_a.as_ref()),
    };
    let (kind, basis, weights, variance) = match cfg.solver {
        Solver::Cholesky => {
            let mut k = kernel_square(&z, n, d, sf2, isa);
            for i in 0..n {
                k[(i, i)] += noise2;
            }
            let diag = sf2 + noise2;
            let (l, jitter) = cholesky_jitter(&k, 1e-10 * diag, 1e-4 * diag, par)?;
            drop(k);
            report.jitter = jitter;
            let mut a = faer::Mat::from_fn(n, 1, |i, _| y[i]);
            faer::linalg::triangular_solve::solve_lower_triangular_in_place(
                l.as_ref(),
                a.as_mut(),
                par,
            );
            faer::linalg::triangular_solve::solve_upper_triangular_in_place(
                l.as_ref().transpose(),
                a.as_mut(),
                par,
            );
            let alpha = a.col_as_slice(0).to_vec();
            let variance = cfg.variance.then(|| VarianceData::Exact {
                chol: pack_lower(l.as_ref()),
            });
            (ModelKind::Cholesky, xs.to_vec(), alpha, variance)
        }
        Solver::Iterative {
            inducing,
            selection,
            rel_tol,
            max_iter,
        } => {
            let m = inducing.min(n);
            let zi = select(
                &z,
                n,
                d,
                m,
                selection,
                &mut rng(cfg.seed, stream::INDUCING),
                isa,
            );
            let ny = Nystrom::new(&z, n, &zi, m, d, sf2, noise2, par, isa)?;
            report.jitter = ny.jitter;
            let c = simd::half_sq_norms(&z, n, d);
            let op = KernelOperator {
                z: &z,
                c: &c,
                n,
                d,
                sf2,
                noise2,
                threads: cfg.fit.threads,
                isa,
            };
            let res = solve(&op, &ny, y, rel_tol, max_iter);
            report.solver_iterations = res.iterations;
            report.solver_rel_residual = res.rel_residual;
            let variance = cfg.variance.then(|| dtc_variance(&ny, &zi, m));
            (ModelKind::Iterative, xs.to_vec(), res.x, variance)
        }
        Solver::Sparse {
            inducing,
            selection,
        } => {
            let m = inducing.min(n);
            let zi = select(
                &z,
                n,
                d,
                m,
                selection,
                &mut rng(cfg.seed, stream::INDUCING),
                isa,
            );
            let ny = Nystrom::new(&z, n, &zi, m, d, sf2, noise2, par, isa)?;
            report.jitter = ny.jitter;
            let w = ny.dtc_weights(y);
            let variance = cfg.variance.then(|| dtc_variance(&ny, &zi, m));
            let basis = soa_to_rows_unscaled(&zi, m, d, &inv_l);
            (ModelKind::Sparse, basis, w, variance)
        }
    };
    if weights.iter().any(|w| !w.is_finite()) {
        return Err(GpError::NotPositiveDefinite {
            n,
            jitter: report.jitter,
        });
    }
    GpModel::from_data(ModelData {
        version: MODEL_VERSION,
        kind,
        dim: d,
        input_scaler: scaler,
        output_mean: ym,
        output_std: ys,
        hyperparams: hyper,
        basis,
        weights,
        variance,
        report,
    })
}
