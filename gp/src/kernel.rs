//! The ARD squared-exponential kernel plus noise (thesis 7.1.7 with one length scale per
//! input, fitrgp's `'ardsquaredexponential'`):
//!
//! `k(x, x') = σ_f² exp(-½ Σ_k (x_k − x'_k)² / l_k²) + σ_n² δ(x, x')`.
//!
//! All hyperparameters here are in standardized units (inputs and target scaled to zero
//! mean, unit standard deviation by [`crate::Standardizer`]).

use serde::{Deserialize, Serialize};

use crate::error::GpError;

/// Hyperparameters of the ARD squared-exponential kernel with Gaussian noise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hyperparams {
    /// One length scale `l_k > 0` per input.
    pub length_scales: Vec<f64>,
    /// Signal standard deviation `σ_f > 0`.
    pub signal_std: f64,
    /// Noise standard deviation `σ_n > 0`.
    pub noise_std: f64,
}

impl Hyperparams {
    /// The same length scale for every one of `dim` inputs.
    pub fn isotropic(dim: usize, length_scale: f64, signal_std: f64, noise_std: f64) -> Self {
        Self {
            length_scales: vec![length_scale; dim],
            signal_std,
            noise_std,
        }
    }

    /// Input dimension.
    pub fn dim(&self) -> usize {
        self.length_scales.len()
    }

    /// Checks `dim` and that every value is positive and finite.
    pub fn validate(&self, dim: usize) -> Result<(), GpError> {
        if self.length_scales.len() != dim {
            return Err(GpError::DimensionMismatch {
                what: "length_scales",
                expected: dim,
                got: self.length_scales.len(),
            });
        }
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if let Some(k) = self.length_scales.iter().position(|&l| !ok(l)) {
            return Err(GpError::InvalidHyperparams(format!(
                "length scale {k} is {}",
                self.length_scales[k]
            )));
        }
        if !ok(self.signal_std) || !ok(self.noise_std) {
            return Err(GpError::InvalidHyperparams(format!(
                "signal_std {} and noise_std {} must be positive and finite",
                self.signal_std, self.noise_std
            )));
        }
        Ok(())
    }

    /// Noise-free covariance `σ_f² exp(-½ Σ (a_k − b_k)²/l_k²)` (reference scalar code).
    pub fn covariance(&self, a: &[f64], b: &[f64]) -> f64 {
        let r2: f64 = a
            .iter()
            .zip(b)
            .zip(&self.length_scales)
            .map(|((x, y), l)| ((x - y) / l).powi(2))
            .sum();
        self.signal_std * self.signal_std * (-0.5 * r2).exp()
    }

    /// `1/l_k`, used to pre-scale points so the kernel needs no division.
    pub(crate) fn inverse_length_scales(&self) -> Vec<f64> {
        self.length_scales.iter().map(|l| 1.0 / l).collect()
    }
}

/// Optimizer coordinates: `θ = [ln l_1 … ln l_d, ln σ_f, ln ν]` with the noise variance
/// `σ_n² = σ_floor² + ν²`, so a noise floor holds without constraints.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LogParams {
    /// `σ_floor²`.
    pub noise_floor2: f64,
}

impl LogParams {
    /// `θ` for given hyperparameters (a noise below the floor maps to a tiny ν).
    pub fn to_theta(self, h: &Hyperparams) -> Vec<f64> {
        let mut t: Vec<f64> = h.length_scales.iter().map(|l| l.ln()).collect();
        t.push(h.signal_std.ln());
        let nu2 = (h.noise_std * h.noise_std - self.noise_floor2).max(1e-6 * self.noise_floor2);
        t.push(if nu2 > 0.0 {
            0.5 * nu2.ln()
        } else {
            h.noise_std.ln()
        });
        t
    }

    /// Hyperparameters for `θ`.
    pub fn to_hyper(self, theta: &[f64]) -> Hyperparams {
        let d = theta.len() - 2;
        let nu2 = (2.0 * theta[d + 1]).exp();
        Hyperparams {
            length_scales: theta[..d].iter().map(|t| t.exp()).collect(),
            signal_std: theta[d].exp(),
            noise_std: (self.noise_floor2 + nu2).sqrt(),
        }
    }
}
