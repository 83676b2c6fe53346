//! What a policy sees and what it chooses.

pub use atoc_allocator::Features;
pub use atoc_allocator::select::Placed;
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
    /// A remote choice priced at the modeled transport instead of the measured one, to see
    /// whether a slow link recovered (a probe): the core's gate lets it go while paused
    /// (`core::gate`).
    pub probe: bool,
}

/// How the core carried out a period's choice, once it is known ([`Policy::settle`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// The horizon whose fresh solution was applied: the choice, or a fallback's shorter one.
    pub horizon: Horizon,
    pub ran: Ran,
}

/// Where the applied command came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ran {
    /// A fresh solution of [`Outcome::horizon`], solved where `placed` says.
    Solved(Placed),
    /// No fresh solution in time (none came, or it was late): the held sequence's input, or
    /// zero, was applied. `time_s` is what the period spent; `remote` whether a request
    /// went out.
    Held {
        omega_d: [f64; 2],
        time_s: f64,
        remote: bool,
    },
}

/// Chooses N and the placement each period (called only once ξ̃ and ξ̃_t exist).
pub trait Policy: Send {
    fn decide(&mut self, ctx: &PolicyContext<'_>) -> Choice;

    /// The horizons it chooses among (an onboard fallback takes the largest that fits).
    fn horizons(&self) -> &[Horizon];

    /// How the last [`Self::decide`]'s choice ran (called once per decision, after it).
    fn settle(&mut self, _outcome: &Outcome) {}

    /// What the GP allocator did (its choices and, when audited, the oracle's score).
    fn allocator_report(&self) -> Option<AllocatorReport> {
        None
    }
}
