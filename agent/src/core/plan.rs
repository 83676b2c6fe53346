//! What a period plans before any solve: the policy's choice and the delay-compensated start.

use atoc_control::DdrState;
use atoc_nmpc::TargetState;
use atoc_protocol::{Horizon, HorizonPrediction};

use crate::config::PlacementMode;
use crate::estimate::TargetEstimate;

/// This period's plan, when there is an estimate to plan from.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub horizon: Horizon,
    pub placement: PlacementMode,
    /// d̂ used for the prediction \[s\].
    pub expected_delay_s: f64,
    /// The policy's own compute-time prediction \[s\].
    pub policy_time_s: Option<f64>,
    pub predictions: Vec<HorizonPrediction>,
    /// ξ̃(t_k).
    pub state: DdrState,
    /// ξ̃_t as the camera gave it (at its stamp).
    pub target: TargetEstimate,
    /// ξ̂(t_k + d̂).
    pub predicted_state: DdrState,
    /// ξ̂_t(t_k + d̂).
    pub predicted_target: TargetState,
    pub warm_start: Option<Vec<f64>>,
    pub request_id: u64,
    /// The policy chose a remote solve, but remote requests are paused: it runs onboard.
    pub remote_paused: bool,
}

/// Output of [`crate::AgentCore::prepare`].
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    pub step: u64,
    pub stamp_ns: u64,
    /// `None` before the first camera estimates, or when they are older than
    /// `camera_max_age_s` (the period commands zero).
    pub plan: Option<Plan>,
    /// Age of the oldest camera estimate when it was too old to act on \[s\].
    pub stale_camera_s: Option<f64>,
}
