//! Clocks handed to the solver: the pool's clock, and the same clock counted in units of one
//! request's time budget.
//!
//! The solver stops when `clock.now_s() − t0 ≥ max_time_s`, with `max_time_s` fixed at
//! construction. Each request brings its own budget `B` (its deadline minus its time in the
//! queue), so the workers' solvers are built with `max_time_s = 1` and given a
//! [`BudgetClock`] that reads `t / B`: the solver then stops after `B` seconds of real time.
//! With no budget (`B = ∞`) the clock stands still and only the iteration limit applies.

use std::sync::Arc;

use atoc_nmpc::Clock;

/// The pool's time source, shared by the intake and the workers: `atoc_bus::MonotonicClock`
/// in the service, a clock the test advances by hand in the tests (so none of them sleeps).
pub type SharedClock = Arc<dyn Clock + Send + Sync>;

/// `inner`'s time divided by a budget: one unit of this clock is the whole budget.
pub struct BudgetClock<'a> {
    inner: &'a dyn Clock,
    per_second: f64,
}

impl<'a> BudgetClock<'a> {
    /// Smallest budget honoured, s: keeps `t / B` finite (a smaller or NaN budget is this).
    pub const MIN_BUDGET_S: f64 = 1e-9;

    /// `budget_s` in seconds; `f64::INFINITY` gives a clock that never advances (no time
    /// limit). Budgets below [`Self::MIN_BUDGET_S`] (or NaN) are raised to it.
    pub fn new(inner: &'a dyn Clock, budget_s: f64) -> Self {
        let budget_s = if budget_s >= Self::MIN_BUDGET_S {
            budget_s
        } else {
            Self::MIN_BUDGET_S
        };
        Self {
            inner,
            per_second: 1.0 / budget_s,
        }
    }
}

impl Clock for BudgetClock<'_> {
    fn now_s(&self) -> f64 {
        self.inner.now_s() * self.per_second
    }
}
