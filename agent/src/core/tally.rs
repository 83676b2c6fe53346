//! The run's counts and solve-time samples. The decision counters are the one count of the
//! totals both the decisions and the report show.

use atoc_protocol::DecisionCounters;

use crate::remote::FallbackReason;
use crate::report::{AgentReport, OverheadStats, Samples, TimesByHorizon};

#[derive(Debug, Clone, Default)]
pub(crate) struct Tally {
    pub counters: DecisionCounters,
    /// The report's own counts (those of `counters` are copied in by [`Self::report`]).
    pub report: AgentReport,
    pub onboard_times: TimesByHorizon,
    pub remote_times: TimesByHorizon,
    /// Remote round trip minus the node's solve time \[s\].
    pub overhead: Samples,
}

impl Tally {
    /// A planned remote solve not used: counted by reason, and in the decision counter the
    /// reason has one.
    pub fn fallback(&mut self, r: FallbackReason) {
        self.report.fallbacks.add(r);
        let c = &mut self.counters;
        match r {
            FallbackReason::NoReply => c.remote_no_reply += 1,
            FallbackReason::Busy => c.remote_busy += 1,
            FallbackReason::Rejected => c.remote_rejected += 1,
            FallbackReason::Late => c.remote_late += 1,
            FallbackReason::NoLiveNode | FallbackReason::BadReply | FallbackReason::QueryError => {}
        }
    }

    /// The report so far, without the policy's part.
    pub fn report(&self) -> AgentReport {
        let mut r = self.report.clone();
        r.set_counts(&self.counters);
        r.onboard_solve_ms = self.onboard_times.report();
        r.remote_solve_ms = self.remote_times.report();
        r.remote_overhead_us = OverheadStats::from_samples(&self.overhead);
        r
    }
}
