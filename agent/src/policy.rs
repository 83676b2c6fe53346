//! The allocation policy: each period, which horizon N and where to solve.
//!
//! The thesis's allocator (7.2.1) predicts, per candidate N, the first input and the compute
//! time with Gaussian processes on the features `[‖e_d‖, e_a, ω_r, ω_l, v_t, ω_t]` and picks
//! `argmin (u_i − ũ)ᵀ C_u (u_i − ũ) + c_T T_i² + J_ext`. It plugs in as a [`Policy`]
//! ([`crate::allocator::AllocatorPolicy`]);
//! [`FixedPolicy`] gives a configured N and placement instead.

pub use atoc_allocator::Features;
use atoc_control::DdrState;
use atoc_nmpc::TargetState;
use atoc_protocol::HorizonPrediction;

use crate::config::{PlacementMode, PolicyConfig, PolicyKind};
use crate::delay::{DelayEstimator, Site};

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

    /// What the GP allocator did (its choices and, when audited, the oracle's score).
    fn allocator_report(&self) -> Option<crate::allocator::AllocatorReport> {
        None
    }
}

/// The policy the configuration names: [`FixedPolicy`], or the GP allocator reading its
/// model file.
pub fn from_config(cfg: &crate::AgentConfig) -> Result<Box<dyn Policy>, crate::ConfigError> {
    Ok(match cfg.policy.kind {
        PolicyKind::Fixed => Box::new(FixedPolicy::from(&cfg.policy)),
        PolicyKind::Allocator => Box::new(crate::allocator::AllocatorPolicy::from_config(cfg)?),
    })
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
