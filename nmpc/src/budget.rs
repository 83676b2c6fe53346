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
    /// at [`PACE_MARGIN`] times the pace of the slowest one so far, it ends within the
    /// budget.
    pub time_s: Option<f64>,
    /// The caller's prior for an iteration's time on the clock (e.g. a timing model), the
    /// pace assumed until a slower one is seen: without it the first iteration's pace is the
    /// set-up's, which is shorter.
    pub iteration_s: Option<f64>,
}

/// An iteration may take this many times the slowest one before it and still end within a
/// time budget. The pace jitters (caches, the OS), and on a clock scaled to a slower
/// processor (`cpu_factor` 60) 30 µs of this machine's jitter are 2 ms of the robot's.
pub const PACE_MARGIN: f64 = 1.5;

impl Budget {
    /// No per-solve limit.
    pub const UNLIMITED: Budget = Budget {
        iterations: None,
        time_s: None,
        iteration_s: None,
    };

    pub fn iterations(n: u32) -> Self {
        Self {
            iterations: Some(n),
            ..Self::UNLIMITED
        }
    }

    pub fn time_s(t: f64) -> Self {
        Self {
            time_s: Some(t),
            ..Self::UNLIMITED
        }
    }

    /// This budget with a prior for an iteration's time (see [`Budget::iteration_s`]).
    pub fn with_iteration_s(self, s: f64) -> Self {
        Self {
            iteration_s: Some(s),
            ..self
        }
    }

    pub fn validate(&self) -> Result<(), NmpcError> {
        for (name, v) in [
            ("budget.time_s", self.time_s),
            ("budget.iteration_s", self.iteration_s),
        ] {
            if let Some(t) = v
                && !(t.is_finite() && t >= 0.0)
            {
                return Err(NmpcError::BadSetting {
                    name,
                    value: t,
                    why: "must be finite and non-negative",
                });
            }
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
    /// [`PACE_MARGIN`]; a parameter only so the tests can show what it is for.
    margin: f64,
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
            slowest_s: budget.iteration_s.unwrap_or(0.0),
            last_s: t0,
            margin: PACE_MARGIN,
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
        let end = now - self.t0 + self.margin * self.slowest_s;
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::cell::Cell;

    /// A clock that the test advances by hand.
    struct Manual(Cell<f64>);

    impl Clock for Manual {
        fn now_s(&self) -> f64 {
            self.0.get()
        }
    }

    /// Runs the meter's loop with the given set-up and iteration times; returns when the
    /// solve ends and how many iterations ran.
    fn run(budget: Budget, setup_s: f64, iterations_s: &[f64]) -> (f64, usize) {
        run_with_margin(budget, setup_s, iterations_s, PACE_MARGIN)
    }

    fn run_with_margin(
        budget: Budget,
        setup_s: f64,
        iterations_s: &[f64],
        margin: f64,
    ) -> (f64, usize) {
        let cfg = NmpcConfig {
            max_iterations: 10_000,
            ..NmpcConfig::default()
        };
        let clock = Manual(Cell::new(0.0));
        let mut meter = Meter::new(&cfg, budget, &clock, 0.0);
        meter.margin = margin;
        clock.0.set(setup_s);
        let mut done = 0;
        for d in iterations_s {
            if meter.stop_before_iteration().is_some() {
                break;
            }
            meter.count_iteration();
            clock.0.set(clock.0.get() + d);
            done += 1;
        }
        (clock.0.get(), done)
    }

    /// A solve whose every iteration takes at most `PACE_MARGIN` times the slowest before
    /// it (the first at most that times the prior) ends within its time budget.
    #[test]
    fn iterations_up_to_the_margin_slower_still_end_within_the_budget() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..2000 {
            let budget_s = rng.random_range(0.1..5.0);
            let prior_s = rng.random_range(0.01..0.2);
            let setup_s = rng.random_range(0.0..0.05);
            let mut slowest = prior_s;
            let times: Vec<f64> = (0..200)
                .map(|_| {
                    let d = slowest * rng.random_range(0.3..PACE_MARGIN);
                    slowest = slowest.max(d);
                    d
                })
                .collect();
            let b = Budget::time_s(budget_s).with_iteration_s(prior_s);
            let (end, done) = run(b, setup_s, &times);
            assert!(
                end <= budget_s + 1e-12,
                "ended at {end} s after {done} iterations, budget {budget_s} s"
            );
        }
    }

    /// Without the margin the same kind of jitter overruns: the property above is not
    /// vacuous. And without a prior, the first iteration is begun on the set-up's pace.
    #[test]
    fn the_margin_and_the_prior_are_what_keep_it_in_time() {
        // Iterations 1.4x slower each time: with a margin of 1.0 the last check lets one
        // begin that ends past the budget.
        let times: Vec<f64> = (0..20).map(|k| 0.1 * 1.4_f64.powi(k)).collect();
        let b = Budget::time_s(1.0).with_iteration_s(0.1);
        let (end, _) = run(b, 0.0, &times);
        assert!(end <= 1.0, "{end}");
        let (end_no_margin, _) = run_with_margin(b, 0.0, &times, 1.0);
        assert!(end_no_margin > 1.0, "{end_no_margin}");

        // A first iteration of 0.5 s after a 0.01 s set-up, budget 0.3 s.
        let (end, done) = run(Budget::time_s(0.3), 0.01, &[0.5]);
        assert_eq!(done, 1, "no prior: begun on the set-up's pace");
        assert!((end - 0.51).abs() < 1e-12, "{end}");
        let (end, done) = run(Budget::time_s(0.3).with_iteration_s(0.4), 0.01, &[0.5]);
        assert_eq!(done, 0, "the prior says it does not fit");
        assert!((end - 0.01).abs() < 1e-12, "{end}");
    }

    #[test]
    fn a_bad_prior_is_refused() {
        for v in [f64::NAN, -1e-3, f64::INFINITY] {
            assert!(Budget::time_s(1.0).with_iteration_s(v).validate().is_err());
        }
        assert!(Budget::time_s(1.0).with_iteration_s(0.0).validate().is_ok());
    }
}
