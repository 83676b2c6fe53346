//! NMPC request/reply on `nmpc/solve/<node>` (a query and its reply).

use serde::{Deserialize, Serialize};

use super::truth::UGV_STATE_LEN;
use crate::horizon::Horizon;
use crate::id::Id;
use crate::kind::MessageKind;
use crate::validate::{Checker, ValidationError};

/// Length of the target `[x, y, θ, v, ω]` (3.2.10-3.2.13).
pub const TARGET_LEN: usize = 5;

/// One NMPC problem: start from `state`, chase `target`, over `horizon` steps.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolveRequest {
    /// Unique per requesting agent; echoed in the reply.
    pub request_id: u64,
    pub robot: Id,
    /// Simulated time of `state` (ns).
    pub stamp_ns: u64,
    /// Prediction horizon N.
    pub horizon: Horizon,
    /// Estimated DDR state `[x, y, θ, i_r, ω_r, e_r, i_l, ω_l, e_l]`.
    pub state: [f64; UGV_STATE_LEN],
    /// Target `[x m, y m, θ rad, v m/s, ω rad/s]`.
    pub target: [f64; TARGET_LEN],
    /// Initial input sequence, `2N` values `[ω_dr(0), ω_dl(0), ω_dr(1), …]` (rad/s).
    pub warm_start: Option<Vec<f64>>,
    /// Time budget from receipt to reply (ns).
    pub deadline_ns: u64,
    /// Fingerprint of the problem the agent solves (`NmpcConfig::problem_fingerprint`: weights,
    /// bounds, tolerance, iteration limit, T_s, robot model): a node whose own differs refuses.
    pub problem: u64,
}

impl SolveRequest {
    pub fn validate(&self) -> Result<(), ValidationError> {
        let c = Checker(MessageKind::SolveRequest);
        c.finite_all("state", &self.state)?;
        c.finite_all("target", &self.target)?;
        if let Some(w) = &self.warm_start {
            let want = 2 * self.horizon.steps();
            if w.len() != want {
                return Err(c.range(
                    "warm_start",
                    format!("{} values, expected 2N = {want}", w.len()),
                ));
            }
            c.finite_all("warm_start", w)?;
        }
        Ok(())
    }
}

/// Why the solver stopped.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum SolveExit {
    Converged,
    MaxIterations,
    /// Stopped at the request's deadline with the best iterate so far.
    TimeBudget,
    NoProgress,
}

/// How a solve went.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolveStatus {
    pub exit: SolveExit,
    pub iterations: u32,
    /// Final optimality residual (solver-defined norm).
    pub residual: f64,
    /// Wall time the solver took, without transport (s).
    pub solve_time_s: f64,
}

/// Result of a request.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SolveOutcome {
    Solved {
        /// `2N` inputs `[ω_dr(0), ω_dl(0), ω_dr(1), …]` (rad/s).
        inputs: Vec<f64>,
        /// Cost of `inputs` (5.1.1).
        cost: f64,
        status: SolveStatus,
    },
    /// Queue full: try elsewhere or solve locally.
    Busy { queue_len: u32 },
    /// The request was malformed or out of range.
    Rejected { reason: String },
}

/// Reply to a [`SolveRequest`], from the node that handled it.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolveReply {
    pub request_id: u64,
    pub node: Id,
    pub outcome: SolveOutcome,
}

impl SolveReply {
    pub fn validate(&self) -> Result<(), ValidationError> {
        let c = Checker(MessageKind::SolveReply);
        if let SolveOutcome::Solved {
            inputs,
            cost,
            status,
        } = &self.outcome
        {
            if inputs.is_empty() || inputs.len() % 2 != 0 {
                return Err(c.range(
                    "inputs",
                    format!("{} values, expected 2N with N ≥ 1", inputs.len()),
                ));
            }
            c.finite_all("inputs", inputs)?;
            c.finite("cost", *cost)?;
            c.finite("residual", status.residual)?;
            c.non_negative("solve_time_s", status.solve_time_s)?;
        }
        Ok(())
    }
}
