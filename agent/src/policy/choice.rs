//! What a policy sees and what it chooses.

pub use atoc_allocator::Features;
use atoc_control::DdrState;
use atoc_nmpc::TargetState;
use atoc_protocol::{Horizon, HorizonPrediction};

use super::report::AllocatorReport;
use crate::config::PlacementMode;
use crate::core::Sequence;
use crate::delay::DelayEstimator;

/// What a policy sees: the estimate at t_k (before delay compensation, which depends on the
/// choice) and what the agent knows of where it can solve.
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
    /// The plan the agent holds (its warm start for whichever horizon is chosen).
    pub held: Option<&'a Sequence>,
}

/// One period's choice.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// N; past `nmpc.max_horizon` it is clamped (and logged).
    pub horizon: Horizon,
    pub placement: PlacementMode,
    /// The policy's own compute-time prediction \[s\] (the GP's T); reported in the decision.
    pub predicted_time_s: Option<f64>,
    /// Per-candidate predictions, reported in the decision (empty without a model).
    pub predictions: Vec<HorizonPrediction>,
}

/// Chooses N and the placement each period (called only once ξ̃ and ξ̃_t exist).
pub trait Policy: Send {
    fn decide(&mut self, ctx: &PolicyContext<'_>) -> Choice;

    /// The horizons it chooses among (an onboard fallback takes the largest that fits).
    fn horizons(&self) -> &[Horizon];

    /// What the GP allocator did (its choices and, when audited, the oracle's score).
    fn allocator_report(&self) -> Option<AllocatorReport> {
        None
    }
}
