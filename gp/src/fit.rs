//! Hyperparameter search: maximize the exact log marginal likelihood ([`crate::lml`]) on a
//! seeded random subset of the training set (fitrgp's `'FitMethod' 'sd'`, active set of
//! 2000 points), by L-BFGS on log parameters ([`crate::lbfgs`]).
//!
//! Restarts: the first start is fitrgp's default (`l_k` = std of input k, `σ_f = σ_n =
//! std(y)/√2`; all 1 or 1/√2 after standardization); the others perturb it by seeded
//! `N(0, 1)` steps in every log parameter. With more than one start, every start is first
//! run for a few iterations on a smaller seeded screening subset; the best one is then
//! refined on the whole fit subset.

use faer::Par;
use serde::{Deserialize, Serialize};

use crate::error::{GpError, check_training};
use crate::kernel::{Hyperparams, LogParams};
use crate::lbfgs::{LbfgsOptions, Objective, minimize};
use crate::lml::ExactLml;
use crate::rng::{normal, rng, stream, subset};

/// Settings of the hyperparameter search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FitConfig {
    /// Points of the fit subset (fitrgp `'ActiveSetSize'`, 2000 for `'sd'`).
    pub subset_size: usize,
    /// Number of starts (the default start plus `restarts − 1` seeded perturbations).
    pub restarts: usize,
    /// Points of the screening subset on which all starts are compared.
    pub screen_size: usize,
    /// L-BFGS iterations per start on the screening subset.
    pub screen_max_iter: usize,
    /// L-BFGS iteration limit on the fit subset.
    pub max_iter: usize,
    /// Stop when the largest gradient component per point is below this.
    pub grad_tol_per_point: f64,
    /// Stop when an iteration improves the likelihood by less than this, relatively.
    pub rel_tol: f64,
    /// Lower bound on the noise standard deviation in standardized target units (fitrgp's
    /// `'SigmaLowerBound'` default is `1e-2·std(y)`).
    pub noise_floor: f64,
    /// Threads for the dense linear algebra (1 = sequential).
    pub threads: usize,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self {
            subset_size: 2000,
            restarts: 3,
            screen_size: 400,
            screen_max_iter: 20,
            max_iter: 100,
            grad_tol_per_point: 1e-6,
            rel_tol: 1e-9,
            noise_floor: 1e-2,
            threads: 1,
        }
    }
}

impl FitConfig {
    pub(crate) fn validate(&self) -> Result<(), GpError> {
        let bad = |m: &str| Err(GpError::InvalidConfig(m.to_string()));
        if self.subset_size == 0 || self.restarts == 0 || self.screen_size == 0 {
            return bad("subset_size, restarts and screen_size must be ≥ 1");
        }
        if self.threads == 0 {
            return bad("threads must be ≥ 1");
        }
        if !(self.noise_floor.is_finite() && self.noise_floor > 0.0) {
            return bad("noise_floor must be positive and finite");
        }
        if !(self.grad_tol_per_point >= 0.0 && self.rel_tol >= 0.0) {
            return bad("tolerances must be ≥ 0");
        }
        Ok(())
    }

    pub(crate) fn par(&self) -> Par {
        if self.threads > 1 {
            Par::rayon(self.threads)
        } else {
            Par::Seq
        }
    }
}

/// What the search did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitStats {
    /// Points in the fit subset.
    pub n_fit: usize,
    /// Log marginal likelihood at the optimum, on the fit subset, standardized units.
    pub log_marginal_likelihood: f64,
    /// L-BFGS iterations on the fit subset.
    pub iterations: usize,
    /// Likelihood evaluations in total (all starts).
    pub evaluations: usize,
    /// Final screening likelihood of every start (empty without screening).
    pub start_scores: Vec<f64>,
    /// Jitter added at the optimum.
    pub jitter: f64,
}

/// `−log p` for the minimizer; undefined where the likelihood is.
struct NegLml<'a>(&'a mut ExactLml);

impl Objective for NegLml<'_> {
    fn value(&mut self, theta: &[f64]) -> Option<f64> {
        self.0.value(theta).ok().map(|v| -v)
    }
    fn gradient(&mut self, grad: &mut [f64]) {
        self.0.gradient(grad);
        grad.iter_mut().for_each(|g| *g = -*g);
    }
}

/// Box on `θ`: length scales in [1e-3, 1e4], `σ_f` in [1e-3, 1e3], `ν` in [1e-6, 1e2]
/// (standardized units).
fn bounds(d: usize) -> (Vec<f64>, Vec<f64>) {
    let mut lo = vec![1e-3f64.ln(); d];
    let mut hi = vec![1e4f64.ln(); d];
    lo.extend([1e-3f64.ln(), 1e-6f64.ln()]);
    hi.extend([1e3f64.ln(), 1e2f64.ln()]);
    (lo, hi)
}

/// Fits hyperparameters to standardized row-major `x` (`d` columns) and `y`.
pub(crate) fn fit_hyperparams(
    x: &[f64],
    d: usize,
    y: &[f64],
    cfg: &FitConfig,
    seed: u64,
) -> Result<(Hyperparams, FitStats), GpError> {
    cfg.validate()?;
    let n = y.len();
    let par = cfg.par();
    let floor2 = cfg.noise_floor * cfg.noise_floor;
    let lp = LogParams {
        noise_floor2: floor2,
    };
    let idx = subset(n, cfg.subset_size, &mut rng(seed, stream::FIT_SUBSET));
    let (lower, upper) = bounds(d);
    let options = |max_iter: usize, npts: usize| LbfgsOptions {
        memory: 8,
        max_iter,
        grad_tol: cfg.grad_tol_per_point * npts as f64,
        rel_tol: cfg.rel_tol,
        lower: lower.clone(),
        upper: upper.clone(),
    };
    let init = Hyperparams::isotropic(
        d,
        1.0,
        std::f64::consts::FRAC_1_SQRT_2,
        std::f64::consts::FRAC_1_SQRT_2,
    );
    let mut starts = vec![lp.to_theta(&init)];
    let mut r = rng(seed, stream::RESTARTS);
    for _ in 1..cfg.restarts {
        let t: Vec<f64> = starts[0].iter().map(|t| t + normal(&mut r)).collect();
        starts.push(t);
    }
    let mut evaluations = 0;
    let mut start_scores = Vec::new();
    let mut best = starts[0].clone();
    let screen = starts.len() > 1;
    let screen_n = cfg.screen_size.min(idx.len());
    if screen {
        // Compare the starts on a screening subset (the fit subset itself if it is small).
        let sub: Vec<usize> = if screen_n < idx.len() {
            let pick = subset(idx.len(), screen_n, &mut r);
            pick.iter().map(|&i| idx[i]).collect()
        } else {
            idx.clone()
        };
        let mut work = ExactLml::new(x, d, &sub, y, floor2, par);
        let mut best_f = f64::INFINITY;
        for s in &starts {
            let res = minimize(
                &mut NegLml(&mut work),
                s,
                &options(cfg.screen_max_iter, sub.len()),
            );
            match res {
                Some(res) => {
                    evaluations += res.evaluations;
                    start_scores.push(-res.f);
                    if res.f < best_f {
                        best_f = res.f;
                        best = res.theta;
                    }
                }
                None => start_scores.push(f64::NEG_INFINITY),
            }
        }
        if !best_f.is_finite() {
            return Err(GpError::OptimizationFailed(
                "no start has a finite likelihood".into(),
            ));
        }
    }
    let mut work = ExactLml::new(x, d, &idx, y, floor2, par);
    let res = minimize(
        &mut NegLml(&mut work),
        &best,
        &options(cfg.max_iter, idx.len()),
    )
    .ok_or_else(|| GpError::OptimizationFailed("likelihood undefined at the start".into()))?;
    evaluations += res.evaluations;
    // Leave the workspace at the optimum to read its jitter.
    let lml = work.value(&res.theta)?;
    Ok((
        lp.to_hyper(&res.theta),
        FitStats {
            n_fit: work.len(),
            log_marginal_likelihood: lml,
            iterations: res.iterations,
            evaluations,
            start_scores,
            jitter: work.jitter(),
        },
    ))
}

/// Log marginal likelihood and its gradient with respect to `[ln l_1 … ln l_d, ln σ_f,
/// ln σ_n]`, exactly on the given data (no standardization, no noise floor). `x` is
/// row-major with `dim` columns.
pub fn log_marginal_likelihood(
    x: &[f64],
    dim: usize,
    y: &[f64],
    hyper: &Hyperparams,
) -> Result<(f64, Vec<f64>), GpError> {
    check_training(x, dim, y)?;
    hyper.validate(dim)?;
    let idx: Vec<usize> = (0..y.len()).collect();
    let mut work = ExactLml::new(x, dim, &idx, y, 0.0, Par::Seq);
    let lp = LogParams { noise_floor2: 0.0 };
    let theta = lp.to_theta(hyper);
    let v = work.value(&theta)?;
    let mut g = vec![0.0; dim + 2];
    work.gradient(&mut g);
    Ok((v, g))
}
