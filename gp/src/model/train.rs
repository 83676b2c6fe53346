//! Fitting: standardization, the hyperparameter search, then the weights by the configured
//! [`Solver`].

use crate::dtc::{Nystrom, cholesky_jitter, kernel_square};
use crate::error::{GpError, check_training};
use crate::fit::{FitStats, fit_hyperparams};
use crate::inducing::{InducingSelection, select};
use crate::kernel::Hyperparams;
use crate::pcg::{KernelOperator, solve};
use crate::points::{pack_lower, soa_scaled_all, soa_to_rows_unscaled};
use crate::rng::{rng, stream};
use crate::scaler::Standardizer;
use crate::simd::{self, Isa};

use super::config::{GpConfig, Solver};
use super::fitted::GpModel;
use super::format::{FitReport, MODEL_VERSION, ModelData, ModelKind, VarianceData};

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
    let z = soa_scaled_all(xs, d, &inv_l);
    let sf2 = hyper.signal_std * hyper.signal_std;
    let noise2 = hyper.noise_std * hyper.noise_std;
    let mut report = FitReport {
        n_train: n,
        hyper_fit: stats,
        solver_iterations: 0,
        solver_rel_residual: 0.0,
        jitter: 0.0,
    };
    let dtc_variance = |ny: &Nystrom, inducing: Vec<f64>| VarianceData::Dtc {
        inducing,
        chol_kmm: pack_lower(ny.l_m.as_ref()),
        chol_a: pack_lower(ny.l_a.as_ref()),
    };
    // The inducing points and their factors: the preconditioner, or the sparse model itself.
    let nystrom = |inducing: usize, selection: InducingSelection| {
        let m = inducing.min(n);
        let mut r = rng(cfg.seed, stream::INDUCING);
        let zi = select(&z, n, d, m, selection, &mut r, isa);
        Nystrom::new(&z, n, &zi, m, d, sf2, noise2, par, isa).map(|ny| (m, zi, ny))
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
            let (m, zi, ny) = nystrom(inducing, selection)?;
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
            let variance = cfg
                .variance
                .then(|| dtc_variance(&ny, soa_to_rows_unscaled(&zi, m, d, &inv_l)));
            (ModelKind::Iterative, xs.to_vec(), res.x, variance)
        }
        Solver::Sparse {
            inducing,
            selection,
        } => {
            let (m, zi, ny) = nystrom(inducing, selection)?;
            report.jitter = ny.jitter;
            let w = ny.dtc_weights(y);
            // The inducing points are the basis: one row-major copy serves both.
            let basis = soa_to_rows_unscaled(&zi, m, d, &inv_l);
            let variance = cfg.variance.then(|| dtc_variance(&ny, basis.clone()));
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
