//! The allocation policy: each period, which horizon N and where to solve.
//!
//! The thesis's allocator (7.2.1) predicts, per candidate N, the first input and the compute
//! time with Gaussian processes on the features `[‖e_d‖, e_a, ω_r, ω_l, v_t, ω_t]` and picks
//! `argmin (u_i − ũ)ᵀ C_u (u_i − ũ) + c_T T_i² + J_ext`. It plugs in as a [`Policy`]; until
//! then [`FixedPolicy`] gives a configured N and placement.

use atoc_control::DdrState;
use atoc_control::ddr::idx;
use atoc_nmpc::TargetState;
use atoc_protocol::HorizonPrediction;

use crate::config::{PlacementMode, PolicyConfig};
use crate::delay::{DelayEstimator, Site};

/// The allocator's inputs of 7.2 (1288–1291, Figure 7.11), from ξ̃ and ξ̃_t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Features {
    /// ‖e_d‖ = ‖p_t − p‖ \[m\] (the GP of 7.1 takes its square: [`Features::distance_sq_m2`]).
    pub distance_m: f64,
    /// e_a = 1 − cos²(θ_t − θ) (6.3.3): 0 when aligned either way (5.1.5b).
    pub alignment: f64,
    pub omega_r_radps: f64,
    pub omega_l_radps: f64,
    pub v_t_mps: f64,
    pub omega_t_radps: f64,
}

impl Features {
    pub fn new(agent: &DdrState, target: &TargetState) -> Self {
        let (dx, dy) = (target.x_m - agent[idx::X], target.y_m - agent[idx::Y]);
        let c = (target.theta_rad - agent[idx::THETA]).cos();
        Self {
            distance_m: dx.hypot(dy),
            alignment: 1.0 - c * c,
            omega_r_radps: agent[idx::OMEGA_R],
            omega_l_radps: agent[idx::OMEGA_L],
            v_t_mps: target.v_mps,
            omega_t_radps: target.omega_radps,
        }
    }

    pub fn distance_sq_m2(&self) -> f64 {
        self.distance_m * self.distance_m
    }

    /// `[‖e_d‖², e_a, ω_r, ω_l, v_t, ω_t]`, the GP input order of 7.1.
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
}

/// What a policy sees: the estimate at t_k (before delay compensation, which depends on the
/// choice) and what the agent knows of its sites.
pub struct PolicyContext<'a> {
    pub step: u64,
    pub stamp_ns: u64,
    /// ξ̃(t_k).
    pub agent: &'a DdrState,
    /// ξ̃_t, at its camera stamp.
    pub target: &'a TargetState,
    pub features: Features,
    /// Compute nodes currently alive.
    pub live_nodes: usize,
    /// Running delay estimates (onboard and remote, per N).
    pub delays: &'a DelayEstimator,
    pub ts_s: f64,
}

impl PolicyContext<'_> {
    /// d̂ for a site and horizon.
    pub fn expected_delay_s(&self, site: Site, horizon: usize) -> f64 {
        self.delays.expected_s(site, horizon)
    }
}

/// One period's choice.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// N, in `1..=nmpc.max_horizon` (out-of-range values are clamped and counted).
    pub horizon: usize,
    pub placement: PlacementMode,
    /// The policy's own compute-time prediction \[s\] (the GP's T); reported in the decision.
    pub predicted_time_s: Option<f64>,
    /// Per-candidate predictions, reported in the decision (empty without a model).
    pub predictions: Vec<HorizonPrediction>,
}

/// Chooses N and the placement each period (called only once ξ̃ and ξ̃_t exist).
pub trait Policy: Send {
    fn decide(&mut self, ctx: &PolicyContext<'_>) -> Choice;
}

/// A constant N and placement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPolicy {
    pub horizon: usize,
    pub placement: PlacementMode,
}

impl From<&PolicyConfig> for FixedPolicy {
    fn from(c: &PolicyConfig) -> Self {
        Self {
            horizon: c.horizon,
            placement: c.placement,
        }
    }
}

impl Policy for FixedPolicy {
    fn decide(&mut self, _ctx: &PolicyContext<'_>) -> Choice {
        Choice {
            horizon: self.horizon,
            placement: self.placement,
            predicted_time_s: None,
            predictions: Vec::new(),
        }
    }
}
