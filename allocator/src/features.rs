//! The allocator's inputs (7.1.1.3, 7.2, Figure 7.11), from ξ̃ and ξ̃_t.
//!
//! Two feature sets ([`FeatureSet`]):
//! - `thesis`: `[‖e_d‖², e_a, ω_r, ω_l, v_t, ω_t]` of 7.1.1.3. It carries no direction: a
//!   target 1 cm to the left and one 1 cm to the right give the same input, yet the NMPC's
//!   first inputs turn opposite ways (and near the target they saturate), so no function of
//!   these features predicts them there.
//! - `body_frame`: the target in the agent's body frame `(x_b, y_b)`, the heading error
//!   `δ = θ_t − θ` as `(sin δ, cos δ)` (continuous, and the sign of travel matters to the
//!   inputs even though J_θ is mod π), then `ω_r, ω_l, v_t, ω_t`. Every quantity the NMPC's
//!   solution depends on apart from the currents and PI integrals, and invariant under a
//!   rigid motion of the world, as the solution is.
//! - `body_frame_full`: `body_frame` plus the motor currents and PI integrals
//!   `i_r, e_r, i_l, e_l`, the rest of ξ the solution depends on.

use atoc_control::DdrState;
use atoc_control::ddr::idx;
use atoc_nmpc::TargetState;
use serde::{Deserialize, Serialize};

/// Names of the `thesis` set's entries, in order (the dataset CSV's feature columns).
pub const FEATURE_NAMES: [&str; 6] = [
    "e_d_sq_m2",
    "e_a",
    "omega_r_radps",
    "omega_l_radps",
    "v_t_mps",
    "omega_t_radps",
];

/// Names of the `body_frame` set's entries, in order.
pub const BODY_FRAME_NAMES: [&str; 8] = [
    "x_b_m",
    "y_b_m",
    "sin_heading_error",
    "cos_heading_error",
    "omega_r_radps",
    "omega_l_radps",
    "v_t_mps",
    "omega_t_radps",
];

/// Names of the `body_frame_full` set's entries, in order.
pub const BODY_FRAME_FULL_NAMES: [&str; 12] = [
    "x_b_m",
    "y_b_m",
    "sin_heading_error",
    "cos_heading_error",
    "omega_r_radps",
    "omega_l_radps",
    "v_t_mps",
    "omega_t_radps",
    "i_r_a",
    "e_r_rad",
    "i_l_a",
    "e_l_rad",
];

/// Largest input dimension of any [`FeatureSet`].
pub const MAX_FEATURE_DIM: usize = 12;

/// Which inputs the GPs take (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureSet {
    /// `[‖e_d‖², e_a, ω_r, ω_l, v_t, ω_t]` (7.1.1.3).
    #[default]
    Thesis,
    /// `[x_b, y_b, sin δ, cos δ, ω_r, ω_l, v_t, ω_t]`.
    BodyFrame,
    /// `body_frame` then `[i_r, e_r, i_l, e_l]`.
    BodyFrameFull,
}

impl FeatureSet {
    pub fn names(self) -> &'static [&'static str] {
        match self {
            FeatureSet::Thesis => &FEATURE_NAMES,
            FeatureSet::BodyFrame => &BODY_FRAME_NAMES,
            FeatureSet::BodyFrameFull => &BODY_FRAME_FULL_NAMES,
        }
    }

    pub fn dim(self) -> usize {
        self.names().len()
    }
}

/// A GP input vector of one [`FeatureSet`], on the stack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpInput {
    values: [f64; MAX_FEATURE_DIM],
    len: usize,
}

impl GpInput {
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }

    /// `v` must be at most [`MAX_FEATURE_DIM`] long.
    pub(crate) fn from_slice(v: &[f64]) -> Self {
        let mut values = [0.0; MAX_FEATURE_DIM];
        values[..v.len()].copy_from_slice(v);
        Self {
            values,
            len: v.len(),
        }
    }
}

/// The quantities both feature sets are made of, for one agent/target pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Features {
    /// ‖e_d‖ = ‖p_t − p‖ \[m\] (the GP of 7.1 takes its square: [`Features::distance_sq_m2`]).
    pub distance_m: f64,
    /// e_a = 1 − cos²(θ_t − θ) (6.3.3): 0 when aligned either way (5.1.5b).
    pub alignment: f64,
    /// The target's position in the agent's body frame (x forward, y left) \[m\].
    pub target_in_body_m: [f64; 2],
    /// δ = θ_t − θ wrapped to (−π, π] \[rad\].
    pub heading_error_rad: f64,
    pub omega_r_radps: f64,
    pub omega_l_radps: f64,
    pub v_t_mps: f64,
    pub omega_t_radps: f64,
    /// Motor currents (i_r, i_l) \[A\] and PI integrals (e_r, e_l) \[rad\].
    pub currents_a: [f64; 2],
    pub integrals_rad: [f64; 2],
}

impl Features {
    pub fn new(agent: &DdrState, target: &TargetState) -> Self {
        let (dx, dy) = (target.x_m - agent[idx::X], target.y_m - agent[idx::Y]);
        let (s, c) = agent[idx::THETA].sin_cos();
        let delta = target.theta_rad - agent[idx::THETA];
        let cd = delta.cos();
        Self {
            distance_m: dx.hypot(dy),
            alignment: 1.0 - cd * cd,
            target_in_body_m: [c * dx + s * dy, -s * dx + c * dy],
            heading_error_rad: delta.sin().atan2(cd),
            omega_r_radps: agent[idx::OMEGA_R],
            omega_l_radps: agent[idx::OMEGA_L],
            v_t_mps: target.v_mps,
            omega_t_radps: target.omega_radps,
            currents_a: [agent[idx::I_R], agent[idx::I_L]],
            integrals_rad: [agent[idx::E_R], agent[idx::E_L]],
        }
    }

    /// From a dataset sample's stored state and target arrays.
    pub fn from_arrays(state: &[f64; 9], target: &[f64; 5]) -> Self {
        Self::new(
            &DdrState::from_column_slice(state),
            &TargetState::from_array(*target),
        )
    }

    pub fn distance_sq_m2(&self) -> f64 {
        self.distance_m * self.distance_m
    }

    /// `[‖e_d‖², e_a, ω_r, ω_l, v_t, ω_t]`, the GP input order of 7.1 ([`FEATURE_NAMES`]).
    pub fn gp_input(&self) -> [f64; 6] {
        [
            self.distance_sq_m2(),
            self.alignment,
            self.omega_r_radps,
            self.omega_l_radps,
            self.v_t_mps,
            self.omega_t_radps,
        ]
    }

    /// The input of `set`, in its [`FeatureSet::names`] order.
    pub fn input(&self, set: FeatureSet) -> GpInput {
        match set {
            FeatureSet::Thesis => GpInput::from_slice(&self.gp_input()),
            FeatureSet::BodyFrame | FeatureSet::BodyFrameFull => {
                let (s, c) = self.heading_error_rad.sin_cos();
                let mut v = [0.0; MAX_FEATURE_DIM];
                v[..8].copy_from_slice(&[
                    self.target_in_body_m[0],
                    self.target_in_body_m[1],
                    s,
                    c,
                    self.omega_r_radps,
                    self.omega_l_radps,
                    self.v_t_mps,
                    self.omega_t_radps,
                ]);
                v[8..].copy_from_slice(&[
                    self.currents_a[0],
                    self.integrals_rad[0],
                    self.currents_a[1],
                    self.integrals_rad[1],
                ]);
                GpInput::from_slice(&v[..set.dim()])
            }
        }
    }
}
