//! Standardization of inputs and targets (fitrgp's zero prior mean, `'BasisFunction' 'none'`,
//! is applied to the standardized target, so far from data the prediction returns to the
//! training mean).

use serde::{Deserialize, Serialize};

use crate::error::GpError;

/// Standard deviations below this (relative to the scale of the values) count as constant:
/// the column is centred but not divided.
const MIN_REL_STD: f64 = 1e-12;

/// Per-column affine map `z = (x − mean) / std`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Standardizer {
    /// Column means.
    pub mean: Vec<f64>,
    /// Column standard deviations (1 for constant columns).
    pub std: Vec<f64>,
}

impl Standardizer {
    /// Fits to `n` rows of `dim` columns stored row-major in `x` (population std).
    pub fn fit(x: &[f64], dim: usize) -> Self {
        let n = x.len() / dim.max(1);
        let mut mean = vec![0.0; dim];
        let mut std = vec![0.0; dim];
        if n == 0 {
            return Self {
                mean,
                std: vec![1.0; dim],
            };
        }
        for row in x.chunks_exact(dim) {
            for (m, v) in mean.iter_mut().zip(row) {
                *m += v;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut scale = vec![0.0f64; dim];
        for row in x.chunks_exact(dim) {
            for k in 0..dim {
                std[k] += (row[k] - mean[k]).powi(2);
                scale[k] = scale[k].max(row[k].abs());
            }
        }
        for k in 0..dim {
            std[k] = (std[k] / n as f64).sqrt();
            let tiny = MIN_REL_STD * scale[k].max(f64::MIN_POSITIVE);
            if std[k].is_nan() || std[k] <= tiny {
                std[k] = 1.0;
            }
        }
        Self { mean, std }
    }

    /// Number of columns.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Writes the standardized `x` into `out`.
    #[inline]
    pub fn apply(&self, x: &[f64], out: &mut [f64]) {
        for (((o, v), m), s) in out.iter_mut().zip(x).zip(&self.mean).zip(&self.std) {
            *o = (v - m) / s;
        }
    }

    pub(crate) fn validate(&self, dim: usize) -> Result<(), GpError> {
        if self.mean.len() != dim || self.std.len() != dim {
            return Err(GpError::InvalidModel(format!(
                "scaler has {} means and {} stds for dimension {dim}",
                self.mean.len(),
                self.std.len()
            )));
        }
        let bad = self.mean.iter().any(|m| !m.is_finite())
            || self.std.iter().any(|s| !(s.is_finite() && *s > 0.0));
        if bad {
            return Err(GpError::InvalidModel(
                "scaler values must be finite, stds positive".into(),
            ));
        }
        Ok(())
    }
}
