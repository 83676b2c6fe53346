//! The command a period emits, how it came about, and the decision that reports it.

use atoc_protocol::{
    Decision, DecisionCounters, DecisionOutcome, Horizon, HorizonPrediction, Id, Placement,
    WheelCmd,
};

use super::solution::FreshSolution;

/// The command a period emits and how it came about.
pub(crate) struct Emitted {
    pub outcome: DecisionOutcome,
    pub omega_d: [f64; 2],
    pub delay_ns: u64,
    pub cost: Option<f64>,
    pub actual_time_s: f64,
    pub reason: Option<String>,
}

/// Decision fields known once a plan exists.
pub(crate) struct DecisionMeta {
    pub horizon: Horizon,
    pub placement: Placement,
    pub predicted_time_s: Option<f64>,
    pub predictions: Vec<HorizonPrediction>,
}

/// `"<remote>; <what>"`, either alone, or `None`.
pub(crate) fn join_reasons(remote: Option<String>, what: Option<&str>) -> Option<String> {
    match what {
        Some(w) => Some(then(remote, w)),
        None => remote,
    }
}

/// `"<first>; <what>"`, or `what` alone.
fn then(first: Option<String>, what: &str) -> String {
    match first {
        Some(r) => format!("{r}; {what}"),
        None => what.to_string(),
    }
}

impl Emitted {
    /// Zero wheel speeds (before the first camera estimates).
    pub fn stopped(reason: &str) -> Self {
        Self::zero(0.0, reason.to_string())
    }

    fn zero(actual_time_s: f64, reason: String) -> Self {
        Self {
            outcome: DecisionOutcome::Stopped,
            omega_d: [0.0, 0.0],
            delay_ns: 0,
            cost: None,
            actual_time_s,
            reason: Some(reason),
        }
    }

    /// The first input of a solution ready in time, applied `delay_ns` after the tick.
    pub fn fresh(s: &FreshSolution, fallback: bool, delay_ns: u64, reason: Option<String>) -> Self {
        Self {
            outcome: if fallback {
                DecisionOutcome::FallbackOnboard
            } else {
                DecisionOutcome::Fresh
            },
            omega_d: [s.inputs[0], s.inputs[1]],
            delay_ns,
            cost: Some(s.cost),
            actual_time_s: s.total_s,
            reason,
        }
    }

    /// The held sequence's element for this period (already onboard: no delay), or zero
    /// when there is none.
    pub fn held(element: Option<[f64; 2]>, actual_time_s: f64, reason: Option<String>) -> Self {
        match element {
            Some(u) => Self {
                outcome: DecisionOutcome::HeldPrevious,
                omega_d: u,
                delay_ns: 0,
                cost: None,
                actual_time_s,
                reason,
            },
            None => Self::zero(actual_time_s, then(reason, "nothing to hold")),
        }
    }

    /// The wheel command (stamp t_k, applied `delay_ns` later).
    pub fn command(&self, robot: &Id, seq: u64, t_k: u64) -> WheelCmd {
        WheelCmd {
            robot: robot.clone(),
            seq,
            stamp_ns: t_k,
            omega_dr_radps: self.omega_d[0],
            omega_dl_radps: self.omega_d[1],
            delay_ns: self.delay_ns,
        }
    }

    /// The decision of command `cmd`; without `meta` no solve was planned.
    pub fn decision(
        self,
        cmd: &WheelCmd,
        meta: Option<DecisionMeta>,
        counters: DecisionCounters,
    ) -> Decision {
        let (horizon, placement, predicted_time_s, predictions) = match meta {
            Some(m) => (
                Some(m.horizon),
                m.placement,
                m.predicted_time_s,
                m.predictions,
            ),
            None => (None, Placement::Onboard, None, Vec::new()),
        };
        Decision {
            stamp_ns: cmd.stamp_ns,
            robot: cmd.robot.clone(),
            cmd_seq: cmd.seq,
            horizon,
            placement,
            outcome: self.outcome,
            predicted_time_s,
            actual_time_s: self.actual_time_s.max(0.0),
            cost: self.cost,
            predictions,
            fallback_reason: self.reason,
            counters,
        }
    }
}
