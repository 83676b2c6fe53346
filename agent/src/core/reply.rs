//! What this period's remote attempt gave: a fresh solution, or why not and the time lost.

use atoc_protocol::{Id, Placement, SolveOutcome, SolveReply};

use super::plan::Plan;
use super::solution::FreshSolution;
use super::tally::Tally;
use crate::delay::{DelayEstimator, TimingModel};
use crate::error::ReplyError;
use crate::remote::{FallbackReason, RemoteAttempt};

/// What a planned remote solve gave.
#[derive(Debug, Default)]
pub(crate) struct RemoteResult {
    /// Why the remote solution is not used (`None` when it is).
    pub reason: Option<FallbackReason>,
    /// Time from t_k lost on the attempt, before an onboard fallback could start \[s\].
    pub lost_s: f64,
    /// The node asked, if any.
    pub node: Option<Id>,
    pub solution: Option<FreshSolution>,
}

/// Judges a remote attempt against its plan, counting it and recording its delay (its
/// [`FallbackReason`] is counted by [`Tally::fallback`]).
pub(crate) struct RemoteJudge<'a> {
    pub timing: TimingModel,
    pub deadline_s: f64,
    pub tally: &'a mut Tally,
    pub delays: &'a mut DelayEstimator,
}

impl RemoteJudge<'_> {
    pub fn judge(mut self, plan: &Plan, attempt: RemoteAttempt) -> RemoteResult {
        let (node, reason, lost_s, solution) = match attempt {
            RemoteAttempt::NotPlanned | RemoteAttempt::NoLiveNode => {
                return RemoteResult {
                    reason: Some(FallbackReason::NoLiveNode),
                    ..RemoteResult::default()
                };
            }
            RemoteAttempt::NoReply { node, waited_s } => {
                let lost = self.timing.lost_s(waited_s, false, self.deadline_s);
                self.delays.record_link_late(&node, lost);
                (node, Some(FallbackReason::NoReply), lost, None)
            }
            RemoteAttempt::Failed {
                node,
                error,
                waited_s,
            } => {
                tracing::warn!(%node, %error, "remote solve failed");
                let lost = self.timing.lost_s(waited_s, true, self.deadline_s);
                (node, Some(FallbackReason::QueryError), lost, None)
            }
            RemoteAttempt::Replied {
                node,
                reply,
                round_trip_s,
            } => {
                let (reason, lost, solution) = self.use_reply(plan, &node, reply, round_trip_s);
                (node, reason, lost, solution)
            }
        };
        self.tally.counters.remote_requests += 1;
        RemoteResult {
            reason,
            lost_s,
            node: Some(node),
            solution,
        }
    }

    /// Uses a decodable reply: `(reason it is not used, time lost, solution)`.
    fn use_reply(
        &mut self,
        plan: &Plan,
        node: &Id,
        reply: SolveReply,
        round_trip_s: f64,
    ) -> (Option<FallbackReason>, f64, Option<FreshSolution>) {
        let n = plan.horizon;
        let timing = self.timing;
        let lost_answered = timing.lost_s(round_trip_s, true, self.deadline_s);
        if let Err(e) = check_reply(plan, &reply) {
            self.tally.report.bad_inputs.replies += 1;
            tracing::warn!(%node, error = %e, "solve reply refused");
            return (Some(FallbackReason::BadReply), lost_answered, None);
        }
        match reply.outcome {
            SolveOutcome::Solved {
                inputs,
                cost,
                status,
            } => {
                self.tally.report.remote_solves += 1;
                let node_s = timing.node_solve_s(status.solve_time_s, n, status.iterations);
                self.tally.remote_times.push(n, node_s);
                self.tally.overhead.push(round_trip_s - status.solve_time_s);
                let total =
                    timing.remote_s(round_trip_s, status.solve_time_s, n, status.iterations);
                self.delays.record_remote(n, total);
                if total > self.deadline_s {
                    self.delays.record_link_late(node, total - node_s);
                    let lost = timing.lost_s(round_trip_s, false, self.deadline_s);
                    return (Some(FallbackReason::Late), lost, None);
                }
                self.delays.record_link(node, total - node_s);
                let solution = FreshSolution {
                    inputs,
                    cost,
                    total_s: total,
                    placement: Placement::Remote { node: node.clone() },
                };
                (None, 0.0, Some(solution))
            }
            SolveOutcome::Busy { .. } => (Some(FallbackReason::Busy), lost_answered, None),
            SolveOutcome::Rejected { reason } => {
                tracing::warn!(%node, %reason, "solve request rejected");
                (Some(FallbackReason::Rejected), lost_answered, None)
            }
        }
    }
}

/// A reply is for this plan's request, with 2N finite inputs and a finite cost.
fn check_reply(plan: &Plan, reply: &SolveReply) -> Result<(), ReplyError> {
    if reply.request_id != plan.request_id {
        return Err(ReplyError::WrongRequest {
            expected: plan.request_id,
            got: reply.request_id,
        });
    }
    if let SolveOutcome::Solved { inputs, cost, .. } = &reply.outcome {
        let expected = 2 * plan.horizon.steps();
        if inputs.len() != expected {
            return Err(ReplyError::WrongLength {
                expected,
                got: inputs.len(),
            });
        }
        if !inputs.iter().all(|v| v.is_finite()) {
            return Err(ReplyError::NonFinite { what: "input" });
        }
        if !cost.is_finite() {
            return Err(ReplyError::NonFinite { what: "cost" });
        }
    }
    Ok(())
}
