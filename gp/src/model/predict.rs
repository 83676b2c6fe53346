//! Allocation-free prediction: the mean alone, or with the latent variance.

use crate::error::{GpError, check_finite, check_len};
use crate::points::forward_solve_packed;
use crate::simd;

use super::fitted::GpModel;
use super::format::VarianceData;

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

impl GpModel {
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
}
