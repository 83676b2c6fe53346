//! Counters and per-horizon solve-time statistics of a pool (for `NodeLoad` and the report).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};

use atoc_nmpc::ExitReason;
use serde::{Deserialize, Serialize};

/// Reply counts since start.
#[derive(Debug, Default)]
pub(crate) struct Counters {
    pub solved: AtomicU64,
    pub busy: AtomicU64,
    pub rejected: AtomicU64,
    /// Of `rejected`: waited in the queue past their deadline.
    pub expired: AtomicU64,
    /// Of `rejected`: the solver refused the instance or returned a non-finite result.
    pub solver_errors: AtomicU64,
    /// Of `rejected`: the request's problem fingerprint was not this node's.
    pub problem_mismatch: AtomicU64,
}

impl Counters {
    pub fn bump(c: &AtomicU64) {
        c.fetch_add(1, Ordering::Relaxed);
    }
    pub fn get(c: &AtomicU64) -> u64 {
        c.load(Ordering::Relaxed)
    }
}

/// Solve times at one horizon (seconds of the service's monotonic clock, solver only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HorizonStats {
    pub horizon: usize,
    pub solves: u64,
    pub mean_s: f64,
    /// Sample standard deviation (0 for one solve).
    pub std_s: f64,
    pub min_s: f64,
    pub max_s: f64,
    pub mean_iterations: f64,
    pub converged: u64,
    /// Solves stopped by the request's time budget.
    pub time_budget_exits: u64,
}

#[derive(Debug, Clone, Default)]
struct Accumulator {
    n: u64,
    // Welford's running mean and sum of squared deviations: no cancellation.
    mean: f64,
    m2: f64,
    min: f64,
    max: f64,
    iterations: u64,
    converged: u64,
    time_budget: u64,
}

/// Per-horizon accumulators.
#[derive(Debug, Default)]
pub(crate) struct SolveTimes {
    by_horizon: BTreeMap<usize, Accumulator>,
}

impl SolveTimes {
    pub fn record(&mut self, horizon: usize, time_s: f64, iterations: u32, exit: ExitReason) {
        let a = self.by_horizon.entry(horizon).or_default();
        a.n += 1;
        if a.n == 1 {
            a.min = time_s;
            a.max = time_s;
        } else {
            a.min = a.min.min(time_s);
            a.max = a.max.max(time_s);
        }
        let d = time_s - a.mean;
        a.mean += d / a.n as f64;
        a.m2 += d * (time_s - a.mean);
        a.iterations += u64::from(iterations);
        match exit {
            ExitReason::Converged => a.converged += 1,
            ExitReason::TimeBudget | ExitReason::BudgetExhausted => a.time_budget += 1,
            ExitReason::MaxIterations | ExitReason::NoProgress => {}
        }
    }

    pub fn snapshot(&self) -> Vec<HorizonStats> {
        self.by_horizon
            .iter()
            .map(|(&horizon, a)| HorizonStats {
                horizon,
                solves: a.n,
                mean_s: a.mean,
                std_s: if a.n > 1 {
                    (a.m2 / (a.n - 1) as f64).sqrt()
                } else {
                    0.0
                },
                min_s: a.min,
                max_s: a.max,
                mean_iterations: a.iterations as f64 / a.n as f64,
                converged: a.converged,
                time_budget_exits: a.time_budget,
            })
            .collect()
    }
}

/// What a pool did, at the end of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoolReport {
    pub workers: usize,
    pub capacity: usize,
    pub solved: u64,
    pub busy: u64,
    /// Every `Rejected` reply: malformed, out of range, expired, solver errors, shutdown.
    pub rejected: u64,
    pub expired: u64,
    pub solver_errors: u64,
    /// Requests for another problem than this node's (weights, bounds, model, ...).
    #[serde(default)]
    pub problem_mismatch: u64,
    /// The most requests ever waiting for a worker at once.
    #[serde(default)]
    pub queue_depth_max: usize,
    /// Requests refused before a worker, by reason (`malformed`, `wrong_version`,
    /// `trailing_bytes`, `non_finite`, `out_of_range`, `wrong_type`, `problem_mismatch`, …).
    #[serde(default)]
    pub refusals: std::collections::BTreeMap<String, u64>,
    pub per_horizon: Vec<HorizonStats>,
}
