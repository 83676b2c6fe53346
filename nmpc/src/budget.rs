//! A solve's budget from its caller's deadline, and the meter that enforces it.
//!
//! The crate reads no clock: time comes from the [`Clock`] the caller passes (wall time, a
//! clock scaled to a slower processor, or one that stands still), and a budget in iterations
//! lets a caller with a *modeled* compute time (deterministic runs) convert its time left
//! into iterations itself.

use crate::clock::Clock;
use crate::config::NmpcConfig;
use crate::error::NmpcError;
use crate::status::ExitReason;

/// Per-solve limits on top of the config's `max_iterations` / `max_time_s`. When one of these
/// stops the solve first, it ends with [`ExitReason::BudgetExhausted`] and the best iterate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Budget {
    /// Iterations at most, all starts of a multi-start together (0: only evaluate the
    /// start(s) and return the best).
    pub iterations: Option<u32>,
    /// Seconds on the solve's clock at most, from the call. An iteration is begun only if,
    /// at the pace of the slowest one so far, it ends within the budget.
    pub time_s: Option<f64>,
}

impl Budget {
    /// No per-solve limit.
    pub const UNLIMITED: Budget = Budget {
        iterations: None,
        time_s: None,
    };

    pub fn iterations(n: u32) -> Self {
        Self {
            iterations: Some(n),
            time_s: None,
        }
    }

    pub fn time_s(t: f64) -> Self {
        Self {
            iterations: None,
            time_s: Some(t),
        }
    }

    pub fn validate(&self) -> Result<(), NmpcError> {
        if let Some(t) = self.time_s
            && !(t.is_finite() && t >= 0.0)
        {
            return Err(NmpcError::BadSetting {
                name: "budget.time_s",
                value: t,
                why: "must be finite and non-negative",
            });
        }
        Ok(())
    }
}

/// Counts one solve's iterations and time against the config's limits and the budget.
pub(crate) struct Meter<'a> {
    clock: &'a dyn Clock,
    t0: f64,
    timed: bool,
    pub iterations: u32,
    max_iterations: u32,
    budget: Budget,
    max_time_s: Option<f64>,
    /// Longest iteration seen, seconds on the clock.
    slowest_s: f64,
    last_s: f64,
}

impl<'a> Meter<'a> {
    pub fn new(cfg: &NmpcConfig, budget: Budget, clock: &'a dyn Clock, t0: f64) -> Self {
        Self {
            clock,
            t0,
            timed: cfg.max_time_s.is_some() || budget.time_s.is_some(),
            iterations: 0,
            max_iterations: cfg.max_iterations,
            budget,
            max_time_s: cfg.max_time_s,
            slowest_s: 0.0,
            last_s: t0,
        }
    }

    /// Whether another iteration may begin; `Some(reason)` when not. Reads the clock once
    /// (only when a time limit is set) and records the pace of the iteration just done.
    pub fn stop_before_iteration(&mut self) -> Option<ExitReason> {
        if self.iterations >= self.max_iterations {
            return Some(ExitReason::MaxIterations);
        }
        if self.budget.iterations.is_some_and(|b| self.iterations >= b) {
            return Some(ExitReason::BudgetExhausted);
        }
        if !self.timed {
            return None;
        }
        let now = self.clock.now_s();
        self.slowest_s = self.slowest_s.max(now - self.last_s);
        self.last_s = now;
        let end = now - self.t0 + self.slowest_s;
        if self.budget.time_s.is_some_and(|b| end > b) {
            return Some(ExitReason::BudgetExhausted);
        }
        if self.max_time_s.is_some_and(|m| end > m) {
            return Some(ExitReason::TimeBudget);
        }
        None
    }

    /// Marks the start of a new descent (a multi-start's next start): its set-up is not an
    /// iteration's pace.
    pub fn restart_pace(&mut self) {
        if self.timed {
            self.last_s = self.clock.now_s();
        }
    }

    pub fn count_iteration(&mut self) {
        self.iterations += 1;
    }
}
