//! Allocator telemetry: what the agent chose each step and how it went.

use serde::{Deserialize, Serialize};

use crate::horizon::Horizon;
use crate::id::Id;
use crate::kind::MessageKind;
use crate::validate::{Checker, ValidationError};

/// Where the step's NMPC was planned to run.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Placement {
    Onboard,
    Remote { node: Id },
}

/// What the applied command came from.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum DecisionOutcome {
    /// This step's planned solve (onboard or remote) arrived in time.
    Fresh,
    /// The remote solve failed or was late; solved onboard instead.
    FallbackOnboard,
    /// No new solution: the next input of the previous sequence was applied.
    HeldPrevious,
    /// Nothing to apply: zero wheel speeds.
    Stopped,
}

/// The allocator's prediction for one candidate horizon.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HorizonPrediction {
    pub horizon: Horizon,
    pub omega_dr_radps: f64,
    pub omega_dl_radps: f64,
    pub time_s: f64,
    pub cost: f64,
}

/// Running totals since the agent started.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecisionCounters {
    pub steps: u64,
    pub onboard_solves: u64,
    pub remote_requests: u64,
    pub remote_fresh: u64,
    pub remote_late: u64,
    pub remote_busy: u64,
    pub remote_rejected: u64,
    pub remote_no_reply: u64,
    pub fallback_onboard: u64,
    pub held_previous: u64,
}

/// One control step's allocation decision.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Decision {
    /// Simulated time of the step's state (ns).
    pub stamp_ns: u64,
    pub robot: Id,
    /// `seq` of the [`crate::WheelCmd`] this step produced.
    pub cmd_seq: u64,
    /// Chosen horizon N*; `None` when no solve was planned (before the first estimates).
    pub horizon: Option<Horizon>,
    pub placement: Placement,
    pub outcome: DecisionOutcome,
    /// Predicted compute time of the chosen option (s); `None` without a model.
    pub predicted_time_s: Option<f64>,
    /// Time from the step's start to the command being ready (s).
    pub actual_time_s: f64,
    /// Cost of the applied solution; `None` when held or stopped.
    pub cost: Option<f64>,
    /// Per-horizon predictions (empty without the GP allocator).
    pub predictions: Vec<HorizonPrediction>,
    pub fallback_reason: Option<String>,
    pub counters: DecisionCounters,
}

impl Decision {
    pub fn validate(&self) -> Result<(), ValidationError> {
        let c = Checker(MessageKind::Decision);
        if let Some(t) = self.predicted_time_s {
            c.non_negative("predicted_time_s", t)?;
        }
        c.non_negative("actual_time_s", self.actual_time_s)?;
        if let Some(j) = self.cost {
            c.finite("cost", j)?;
        }
        for (i, p) in self.predictions.iter().enumerate() {
            c.finite_at("predictions.omega_dr_radps", i, p.omega_dr_radps)?;
            c.finite_at("predictions.omega_dl_radps", i, p.omega_dl_radps)?;
            c.finite_at("predictions.time_s", i, p.time_s)?;
            c.finite_at("predictions.cost", i, p.cost)?;
        }
        Ok(())
    }
}
