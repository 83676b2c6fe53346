//! A fitted model: its serialized data, the layout prediction derives from it, accessors.

use crate::error::GpError;
use crate::kernel::Hyperparams;
use crate::points::soa_scaled_all;
use crate::scaler::Standardizer;
use crate::simd::{self, Isa};

use super::format::{
    FitReport, ModelData, ModelKind, VarianceData, check_supported, check_version, validate,
};

/// Derived, not serialized: SoA scaled points and folded weights.
#[derive(Clone, Debug)]
pub(super) struct Runtime {
    pub(super) isa: Isa,
    pub(super) inv_l: Vec<f64>,
    pub(super) m: usize,
    pub(super) z: Vec<f64>,
    /// `−½‖z_j‖²` of the basis points (for [`simd::kernel_dot_norm`]).
    pub(super) c: Vec<f64>,
    /// `s_y σ_f² w`.
    pub(super) w: Vec<f64>,
    /// DTC inducing points (SoA, scaled), their `−½‖z‖²` and count.
    pub(super) z_var: Vec<f64>,
    pub(super) c_var: Vec<f64>,
    pub(super) m_var: usize,
}

/// A fitted Gaussian process for one scalar output.
#[derive(Clone, Debug)]
pub struct GpModel {
    pub(super) data: ModelData,
    pub(super) rt: Runtime,
}

impl GpModel {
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

    /// Serializes the model (JSON, with its version).
    pub fn to_bytes(&self) -> Vec<u8> {
        serde_json::to_vec(&self.data).expect("model data serializes")
    }

    /// Reads bytes from [`Self::to_bytes`]: a version other than
    /// [`MODEL_VERSION`](crate::MODEL_VERSION) or an inconsistent model is a typed error.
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
        check_supported(data.version)?;
        validate(&data)?;
        let d = data.dim;
        let inv_l = data.hyperparams.inverse_length_scales();
        let m = data.weights.len();
        let z = soa_scaled_all(&data.basis, d, &inv_l);
        let h = &data.hyperparams;
        let fold = h.signal_std * h.signal_std * data.output_std;
        let w = data.weights.iter().map(|w| w * fold).collect();
        let (z_var, m_var) = match &data.variance {
            Some(VarianceData::Dtc { inducing, .. }) => {
                (soa_scaled_all(inducing, d, &inv_l), inducing.len() / d)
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
