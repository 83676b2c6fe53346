//! What the GP allocator did over a run, and its score against the oracle.

use std::collections::BTreeMap;

use atoc_allocator::calibration::CalibrationSet;
use atoc_protocol::Horizon;
use serde::{Deserialize, Serialize};

/// What the allocator did over a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AllocatorReport {
    /// Decisions made with the model.
    pub decisions: u64,
    /// Chosen horizons (allocator's choice) and how often.
    pub choices: BTreeMap<Horizon, u64>,
    /// Choices priced as external (sent to a node when one was live).
    pub external_choices: u64,
    /// Choices sent to a node, by horizon (placement by horizon; the rest ran onboard).
    #[serde(default)]
    pub remote_choices: BTreeMap<Horizon, u64>,
    /// Per second of simulated time (index = whole seconds of the tick stamp): `[decisions,
    /// sent to a node]`, to see the placement follow the link.
    #[serde(default)]
    pub remote_by_second: Vec<[u64; 2]>,
    /// Periods the model could not predict (bad features): the fallback horizon was used.
    pub prediction_failures: u64,
    pub audit: Option<AuditReport>,
}

/// The allocator scored against the oracle (see [`super::AllocatorPolicy`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AuditReport {
    pub steps: u64,
    /// Whether the applied choice was the oracle's (`apply = "oracle"`).
    pub applied_oracle: bool,
    pub oracle_choices: BTreeMap<Horizon, u64>,
    /// Steps where the allocator chose the oracle's horizon.
    pub agreements: u64,
    /// Σ_k J_k of the allocator's choices, with actual (u, T), each priced as the core ran
    /// it (`atoc_allocator::select::price_as_placed`): where it was solved, a fallback with
    /// its wait, a held input as the input it was.
    pub cost_allocator: f64,
    /// Scored periods whose choice fell back onboard after a request gave nothing usable.
    #[serde(default)]
    pub scored_fallbacks: u64,
    /// Scored periods that applied the held sequence (or zero): no fresh solution in time.
    #[serde(default)]
    pub scored_held: u64,
    /// Σ_k J_k of the oracle's choices.
    pub cost_oracle: f64,
    /// (cost_allocator − cost_oracle) / cost_oracle.
    pub regret_fraction: f64,
    /// Per horizon: the regret of choosing it in every scored step (same steps, same held
    /// plans): what the allocator's predictions have to beat. Where it fits no budget, at the
    /// cheaper place it could have run.
    #[serde(default)]
    pub constant_regret: BTreeMap<Horizon, f64>,
    /// Per horizon: RMS of the predicted minus actual first input (both wheels) and time.
    pub prediction_rms: Vec<PredictionError>,
    /// Audit solves that failed (the step is then not scored).
    pub solver_errors: u64,
    /// The scored periods as `atoc calibrate` fits on them (uncalibrated predicted input
    /// terms, the rest of each predicted cost, eligibility, actual costs), at most
    /// [`super::audit::CALIBRATION_PERIODS_MAX`]; in-process only (not serialized).
    #[serde(skip)]
    pub calibration: CalibrationSet,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictionError {
    pub horizon: Horizon,
    pub n: u64,
    pub omega_dr_rms_radps: f64,
    pub omega_dl_rms_radps: f64,
    pub time_rms_s: f64,
    /// Mean actual time, to read the time error against \[s\].
    pub time_mean_s: f64,
}
