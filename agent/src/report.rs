//! [`AgentReport`]: what one agent did over a run (printed by `atoc run` and the binary).
//!
//! Percentiles are nearest-rank ([`atoc_control::stats::percentile_sorted`]).

use std::collections::BTreeMap;
use std::fmt;

pub use atoc_control::stats::{SAMPLES_KEPT, Samples};
use atoc_protocol::{DecisionCounters, DecisionOutcome, Horizon};
use serde::{Deserialize, Serialize};

use crate::policy::AllocatorReport;
use crate::remote::FallbackReason;

/// Solve-time statistics of one horizon \[ms\].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HorizonTimes {
    pub horizon: Horizon,
    pub count: u64,
    pub mean_ms: f64,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

impl HorizonTimes {
    pub fn from_samples(horizon: Horizon, s: &Samples) -> Option<Self> {
        let (count, mean_ms, p50_ms, p99_ms, max_ms) = s.summary(1e3)?;
        Some(Self {
            horizon,
            count,
            mean_ms,
            p50_ms,
            p99_ms,
            max_ms,
        })
    }
}

/// Remote overhead, round trip minus the node's solve time \[µs\].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OverheadStats {
    pub count: u64,
    pub mean_us: f64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

impl OverheadStats {
    pub fn from_samples(s: &Samples) -> Option<Self> {
        let (count, mean_us, p50_us, p99_us, max_us) = s.summary(1e6)?;
        Some(Self {
            count,
            mean_us,
            p50_us,
            p99_us,
            max_us,
        })
    }
}

/// Steps by what their command came from.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutcomeCounts {
    pub fresh: u64,
    pub fallback_onboard: u64,
    pub held_previous: u64,
    pub stopped: u64,
}

impl OutcomeCounts {
    pub fn add(&mut self, o: DecisionOutcome) {
        *match o {
            DecisionOutcome::Fresh => &mut self.fresh,
            DecisionOutcome::FallbackOnboard => &mut self.fallback_onboard,
            DecisionOutcome::HeldPrevious => &mut self.held_previous,
            DecisionOutcome::Stopped => &mut self.stopped,
        } += 1;
    }
}

/// Planned remote solves not used, by reason.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FallbackCounts {
    pub no_live_node: u64,
    pub no_reply: u64,
    pub busy: u64,
    pub rejected: u64,
    pub late: u64,
    pub bad_reply: u64,
    pub query_error: u64,
}

impl FallbackCounts {
    pub fn add(&mut self, r: FallbackReason) {
        *match r {
            FallbackReason::NoLiveNode => &mut self.no_live_node,
            FallbackReason::NoReply => &mut self.no_reply,
            FallbackReason::Busy => &mut self.busy,
            FallbackReason::Rejected => &mut self.rejected,
            FallbackReason::Late => &mut self.late,
            FallbackReason::BadReply => &mut self.bad_reply,
            FallbackReason::QueryError => &mut self.query_error,
        } += 1;
    }

    pub fn total(&self) -> u64 {
        self.no_live_node
            + self.no_reply
            + self.busy
            + self.rejected
            + self.late
            + self.bad_reply
            + self.query_error
    }
}

/// Decisions made on inputs older than the tick.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StaleCounts {
    /// Steps whose agent pose was stamped before t_k.
    pub camera_ugv: u64,
    /// Steps whose target estimate was stamped before t_k.
    pub camera_uav: u64,
    /// Steps whose last encoder reading was before t_k.
    pub encoders: u64,
    /// Lockstep waits for the camera that ran out (`camera_wait_s`).
    pub camera_wait_timeouts: u64,
    /// Target estimates the camera marked as held (`valid == false`) when used.
    pub target_held_by_camera: u64,
}

/// Inputs refused at the entry (the agent went on without them).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BadInputCounts {
    pub encoders: u64,
    pub camera_ugv: u64,
    pub camera_uav: u64,
    pub ticks: u64,
    pub replies: u64,
    /// Samples the bus could not decode or validate, and wrong message types.
    pub bus_rejected: u64,
    pub encoders_dropped: u64,
    /// Every refusal of the bus and of the agent by reason (`malformed`, `wrong_version`,
    /// `trailing_bytes`, `non_finite`, `wrong_type`, `wrong_robot`, `out_of_order`,
    /// `far_future`, `inconsistent_tick`, `queue_full`, …).
    #[serde(default)]
    pub reasons: BTreeMap<String, u64>,
    /// Samples the full inbox dropped (oldest first).
    #[serde(default)]
    pub inbox_dropped: u64,
    /// Most samples waiting in the inbox at once.
    #[serde(default)]
    pub inbox_high_water: u64,
}

/// One agent's run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AgentReport {
    pub robot: String,
    /// Periods served (one command and one decision each).
    pub steps: u64,
    /// Realtime: ticks skipped because a newer one was already waiting.
    pub skipped_ticks: u64,
    pub outcomes: OutcomeCounts,
    /// Onboard solves run (planned or fallback).
    pub onboard_solves: u64,
    pub remote_requests: u64,
    /// Remote requests answered `Solved`.
    pub remote_solves: u64,
    /// Remote solutions applied.
    pub remote_fresh: u64,
    pub fallbacks: FallbackCounts,
    pub held_previous: u64,
    /// Solutions ready too late for their period (after the next tick): the held sequence
    /// (or zero) was applied instead.
    pub missed_deadlines: u64,
    /// Zero commands before the first camera estimates.
    pub stopped_no_estimate: u64,
    /// Zero commands because nothing was left to hold.
    pub stopped_no_sequence: u64,
    /// Zero commands because the camera estimates were older than `camera_max_age_s`.
    #[serde(default)]
    pub stopped_stale_camera: u64,
    /// Periods whose planned remote solve ran onboard because remote requests were paused
    /// (replies not back in time; see `remote_pause_after`).
    #[serde(default)]
    pub remote_paused: u64,
    /// Oldest camera estimate acted on (pose or target, at its tick) \[s\].
    #[serde(default)]
    pub camera_age_max_s: f64,
    /// Onboard solves that returned an error.
    pub solver_errors: u64,
    /// Onboard solves stopped by their deadline budget (`BudgetExhausted`, best iterate
    /// applied), and periods where no solve fitted the time left (the held sequence applied).
    #[serde(default)]
    pub budget_stops: u64,
    #[serde(default)]
    pub budget_skips: u64,
    /// Onboard fallbacks solved at a shorter horizon than planned, the largest that fitted
    /// the time the remote attempt left.
    #[serde(default)]
    pub fallback_shortened: u64,
    /// Paused remote solves (`remote_paused`) run onboard at a shorter horizon than planned,
    /// the largest expected to fit the period, as a fallback's.
    #[serde(default)]
    pub paused_shortened: u64,
    /// Commands or decisions the bus refused to publish.
    pub publish_errors: u64,
    /// Compute time of onboard solves per N (× cpu_factor, or modeled).
    pub onboard_solve_ms: Vec<HorizonTimes>,
    /// Node solve time of remote solves per N (as reported, or modeled).
    pub remote_solve_ms: Vec<HorizonTimes>,
    pub remote_overhead_us: Option<OverheadStats>,
    pub stale_inputs: StaleCounts,
    pub bad_inputs: BadInputCounts,
    /// The GP allocator's choices and audit (absent with the fixed policy).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub allocator: Option<AllocatorReport>,
}

impl AgentReport {
    /// Copies in the totals the decisions carry: [`DecisionCounters`] is their one count.
    pub fn set_counts(&mut self, c: &DecisionCounters) {
        self.steps = c.steps;
        self.onboard_solves = c.onboard_solves;
        self.remote_requests = c.remote_requests;
        self.remote_fresh = c.remote_fresh;
        self.held_previous = c.held_previous;
    }
}

/// Solve-time samples per horizon.
#[derive(Debug, Clone, Default)]
pub struct TimesByHorizon(BTreeMap<Horizon, Samples>);

impl TimesByHorizon {
    pub fn push(&mut self, horizon: Horizon, t_s: f64) {
        self.0.entry(horizon).or_default().push(t_s);
    }

    pub fn report(&self) -> Vec<HorizonTimes> {
        self.0
            .iter()
            .filter_map(|(n, s)| HorizonTimes::from_samples(*n, s))
            .collect()
    }
}

fn times(f: &mut fmt::Formatter<'_>, what: &str, v: &[HorizonTimes]) -> fmt::Result {
    for t in v {
        writeln!(
            f,
            "  {what} N={:<3} n={:<6} mean {:.3} p50 {:.3} p99 {:.3} max {:.3} ms",
            t.horizon, t.count, t.mean_ms, t.p50_ms, t.p99_ms, t.max_ms
        )?;
    }
    Ok(())
}

impl fmt::Display for AgentReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = &self.outcomes;
        writeln!(
            f,
            "agent {}: {} steps (fresh {}, fallback {}, held {}, stopped {}), {} skipped ticks",
            self.robot,
            self.steps,
            o.fresh,
            o.fallback_onboard,
            o.held_previous,
            o.stopped,
            self.skipped_ticks
        )?;
        writeln!(
            f,
            "  solves: {} onboard, {} remote requests ({} solved, {} applied); {} missed deadlines",
            self.onboard_solves,
            self.remote_requests,
            self.remote_solves,
            self.remote_fresh,
            self.missed_deadlines
        )?;
        let fb = &self.fallbacks;
        writeln!(
            f,
            "  remote not used: no live node {}, no reply {}, busy {}, rejected {}, late {}, bad reply {}, query error {}; {} fallbacks and {} paused at a shorter N",
            fb.no_live_node,
            fb.no_reply,
            fb.busy,
            fb.rejected,
            fb.late,
            fb.bad_reply,
            fb.query_error,
            self.fallback_shortened,
            self.paused_shortened
        )?;
        times(f, "onboard ", &self.onboard_solve_ms)?;
        times(f, "remote", &self.remote_solve_ms)?;
        if let Some(o) = &self.remote_overhead_us {
            writeln!(
                f,
                "  remote overhead: n={} p50 {:.0} p99 {:.0} max {:.0} µs",
                o.count, o.p50_us, o.p99_us, o.max_us
            )?;
        }
        let s = &self.stale_inputs;
        let b = &self.bad_inputs;
        write!(
            f,
            "  stale: pose {}, target {}, encoders {}, camera wait timeouts {}; bad input: encoders {}, pose {}, target {}, ticks {}, replies {}, bus {}; stopped: no estimate {}, nothing to hold {}; solver errors {}",
            s.camera_ugv,
            s.camera_uav,
            s.encoders,
            s.camera_wait_timeouts,
            b.encoders,
            b.camera_ugv,
            b.camera_uav,
            b.ticks,
            b.replies,
            b.bus_rejected,
            self.stopped_no_estimate,
            self.stopped_no_sequence,
            self.solver_errors
        )
    }
}
