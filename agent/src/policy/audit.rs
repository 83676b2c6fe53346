//! The oracle that audits the GP allocator: every candidate horizon solved for real.
//!
//! Each period it solves every candidate onboard, from ξ̃(t_k) and ξ̃_t as the GPs see them,
//! each horizon warm-started from the plan the agent holds (as the agent's own solve of
//! whichever horizon it chooses is), so it knows the actual `(u_i, T_i)` that choosing
//! horizon i now would give, and the choice the cost 7.2.1 would make on them. (Until
//! 2026-12-22 each horizon warm-started from its own previous audit solution: that measured
//! what always running horizon i would give, a chain that drifts from the agent's plan into
//! other local minima; docs/allocator.md.) It scores the allocator's
//! choice against that one with the actual values: the regret
//! `Σ_k (J_k(chosen) − J_k(oracle)) / Σ_k J_k(oracle)`, and the prediction errors. The choice
//! is scored once the core has carried it out ([`super::Policy::settle`]), as it ran: where it
//! was solved, a fallback with the time its request lost, a held input as that input. Its solves
//! are not timed into the run: they are extra work done for the report only.

use atoc_allocator::calibration::CalibrationSet;
use atoc_allocator::select::{
    Candidate, Placed, SelectionWeights, price, price_as_placed, select_into,
};
use atoc_bus::MonotonicClock;
use atoc_control::DdrModel;
use atoc_nmpc::{Clock, NmpcSolver, WarmStart};
use atoc_protocol::Horizon;

use super::choice::{PolicyContext, Ran};
use super::report::{AuditReport, PredictionError};
use crate::config::AgentConfig;
use crate::delay::TimingModel;
use crate::error::ConfigError;

/// What choosing `c` would have cost had it been the choice in every period (its cost
/// `cost` as the oracle prices it), for the constant baselines. A candidate that fits nowhere
/// is what a constant choice would still have to run: priced at the cheaper of the places it
/// could have been sent to, as it would have run there ([`price_as_placed`]), not at the
/// onboard solve `price` assumes for a candidate only chosen when nothing else is left.
fn constant_cost(
    c: &Candidate,
    cost: f64,
    u_ref: [f64; 2],
    weights: &SelectionWeights,
    remote_available: bool,
) -> f64 {
    if !price(c, weights, remote_available).fits_nowhere {
        return cost;
    }
    let onboard = price_as_placed(c, weights, Placed::Onboard);
    let rest = if remote_available {
        onboard.min(price_as_placed(c, weights, Placed::Node))
    } else {
        onboard
    };
    c.input_term(u_ref, weights) + rest
}

#[derive(Debug, Clone, Default)]
struct ErrorSums {
    n: u64,
    dr2: f64,
    dl2: f64,
    t2: f64,
    t: f64,
}

/// Periods kept for calibration: about 2 h at 25 Hz, so a long audited run stays bounded.
pub const CALIBRATION_PERIODS_MAX: usize = 200_000;

/// Solves every candidate for real (module docs).
pub(super) struct Oracle {
    /// The candidates, in the policy's order.
    horizons: Vec<Horizon>,
    solver: NmpcSolver,
    /// The warm start of the candidate being solved.
    warm: Vec<f64>,
    timing: TimingModel,
    clock: MonotonicClock,
    actual: Vec<Candidate>,
    costs: Vec<f64>,
    /// Per candidate of the last scored step: whether its actual time reached `T_ext`.
    pub(super) external: Vec<bool>,
    errors: Vec<ErrorSums>,
    /// Per candidate: Σ_k J_k had it been chosen in every scored step.
    cost_constant: Vec<f64>,
    /// Per candidate of the scored step: predicted input term, rest of the cost, eligible.
    calib_input: Vec<f64>,
    calib_rest: Vec<f64>,
    calib_eligible: Vec<bool>,
    calib_time: Vec<f64>,
    report: AuditReport,
}

impl Oracle {
    pub(super) fn new(
        cfg: &AgentConfig,
        candidates: &[Horizon],
        apply: bool,
    ) -> Result<Self, ConfigError> {
        let horizons = candidates.len();
        let model = DdrModel::new(cfg.ddr).map_err(|e| ConfigError::Invalid {
            field: "ddr",
            reason: e.to_string(),
        })?;
        let solver = NmpcSolver::new(model, cfg.nmpc).map_err(ConfigError::Nmpc)?;
        Ok(Self {
            horizons: candidates.to_vec(),
            solver,
            warm: Vec::with_capacity(2 * cfg.nmpc.max_horizon),
            timing: TimingModel::new(cfg),
            clock: MonotonicClock::new(),
            actual: Vec::with_capacity(horizons),
            costs: vec![0.0; horizons],
            external: vec![false; horizons],
            errors: vec![ErrorSums::default(); horizons],
            cost_constant: vec![0.0; horizons],
            calib_input: vec![0.0; horizons],
            calib_rest: vec![0.0; horizons],
            calib_eligible: vec![false; horizons],
            calib_time: vec![0.0; horizons],
            report: AuditReport {
                applied_oracle: apply,
                calibration: CalibrationSet::new(horizons),
                ..AuditReport::default()
            },
        })
    }

    /// Solves every candidate; `false` when one failed (the step is not scored).
    /// Remote times as the policy prices them ([`super::gp::set_remote_times`]), from the
    /// actual onboard times.
    pub(super) fn solve_all(
        &mut self,
        ctx: &PolicyContext<'_>,
        link_s: Option<f64>,
        cpu_factor: f64,
    ) -> bool {
        self.actual.clear();
        let ts_ns = atoc_control::time::s_to_ns(ctx.ts_s);
        for &h in &self.horizons {
            let n = h.steps();
            let warm = match ctx.held {
                Some(seq) if seq.warm_start_into(ctx.stamp_ns, ts_ns, h, &mut self.warm) => {
                    WarmStart::Sequence(&self.warm)
                }
                _ => WarmStart::Cold,
            };
            let t0 = self.clock.now_s();
            let sol = match self
                .solver
                .solve(ctx.agent, ctx.target, n, warm, &self.clock)
            {
                Ok(s) => s,
                Err(e) => {
                    tracing::debug!(error = %e, horizon = %h, "audit solve failed");
                    self.report.solver_errors += 1;
                    return false;
                }
            };
            let measured_s = self.clock.now_s() - t0;
            let time_s = self.timing.onboard_s(measured_s, h, sol.status.iterations);
            tracing::trace!(
                horizon = h.get(),
                exit = ?sol.status.exit,
                iterations = sol.status.iterations,
                cost = sol.status.cost,
                "audit solve"
            );
            self.actual
                .push(Candidate::onboard(h.get(), sol.first_input(), time_s));
        }
        super::gp::set_remote_times(&mut self.actual, link_s, cpu_factor);
        true
    }

    /// The oracle's choice on the last solved candidates (eq. 7.2.1 on the actual values),
    /// each at its cheaper place that fits.
    pub(super) fn best(
        &mut self,
        weights: &SelectionWeights,
        remote_available: bool,
    ) -> Option<usize> {
        select_into(
            &self.actual,
            weights,
            remote_available,
            &mut self.costs,
            &mut self.external,
        )
        .ok()
    }

    /// What the allocator's choice cost as it `ran` (a fresh solution of candidate `applied`,
    /// or a held input), on the actual values: the input term of the applied input and the
    /// rest where it ran ([`price_as_placed`]). A remote solve whose actual time lands just
    /// over `T_ext` is still the remote solve the run made, not the onboard solve of many
    /// times its length that `price` assumes for a candidate that fits nowhere; a fallback
    /// pays the wait, the onboard solve and the request.
    fn cost_as_ran(
        &self,
        applied: usize,
        ran: &Ran,
        u_ref: [f64; 2],
        weights: &SelectionWeights,
    ) -> Option<f64> {
        Some(match *ran {
            Ran::Solved(placed) => {
                let c = self.actual.get(applied)?;
                c.input_term(u_ref, weights) + price_as_placed(c, weights, placed)
            }
            Ran::Held {
                omega_d,
                time_s,
                remote,
            } => {
                // After a request, the whole period's time is the wait plus the request.
                let placed = if remote {
                    Placed::AfterRemote { lost_s: 0.0 }
                } else {
                    Placed::Onboard
                };
                let c = Candidate::onboard(0, omega_d, time_s);
                c.input_term(u_ref, weights) + price_as_placed(&c, weights, placed)
            }
        })
    }

    /// Scores the allocator's choice `chosen` (an index into the candidates),
    /// which `ran` so (with candidate `applied`'s solution, when fresh), against the oracle;
    /// returns the oracle's index.
    ///
    /// The oracle's candidates are priced at their cheaper place that fits (eq. 7.2.1 on the
    /// actual values); the allocator's choice as it ran ([`Self::cost_as_ran`]).
    pub(super) fn score(
        &mut self,
        predicted: &[Candidate],
        chosen: usize,
        applied: usize,
        ran: &Ran,
        weights: &SelectionWeights,
        remote_available: bool,
    ) -> Option<usize> {
        let best = self.best(weights, remote_available)?;
        let horizons = &self.horizons;
        let u_ref = self.actual.iter().max_by_key(|a| a.horizon)?.u_radps;
        let cost_chosen = self.cost_as_ran(applied, ran, u_ref, weights)?;
        tracing::trace!(
            chosen = horizons[chosen].get(),
            applied = horizons[applied].get(),
            ran = ?ran,
            oracle = horizons[best].get(),
            cost_chosen,
            cost_oracle = self.costs[best],
            costs = ?self.costs,
            actual = ?self.actual.iter().map(|a| (a.u_radps, a.time_s)).collect::<Vec<_>>(),
            predicted = ?predicted.iter().map(|p| (p.u_radps, p.input_sq_radps2, p.time_s)).collect::<Vec<_>>(),
            "audited period"
        );
        let r = &mut self.report;
        r.steps += 1;
        match ran {
            Ran::Solved(Placed::AfterRemote { .. }) => r.scored_fallbacks += 1,
            Ran::Held { .. } => r.scored_held += 1,
            Ran::Solved(_) => {}
        }
        *r.oracle_choices.entry(horizons[best]).or_default() += 1;
        r.agreements += u64::from(best == chosen);
        r.cost_allocator += cost_chosen;
        r.cost_oracle += self.costs[best];
        for (i, sum) in self.cost_constant.iter_mut().enumerate() {
            *sum += constant_cost(
                &self.actual[i],
                self.costs[i],
                u_ref,
                weights,
                remote_available,
            );
        }
        self.record_calibration(predicted, weights, remote_available);
        for ((e, p), a) in self.errors.iter_mut().zip(predicted).zip(&self.actual) {
            let (dr, dl, dt) = (
                p.u_radps[0] - a.u_radps[0],
                p.u_radps[1] - a.u_radps[1],
                p.time_s - a.time_s,
            );
            e.n += 1;
            e.dr2 += dr * dr;
            e.dl2 += dl * dl;
            e.t2 += dt * dt;
            e.t += a.time_s;
        }
        Some(best)
    }

    /// Adds the scored period to the calibration set (uncalibrated predicted input terms).
    fn record_calibration(
        &mut self,
        predicted: &[Candidate],
        weights: &SelectionWeights,
        remote_available: bool,
    ) {
        let set = &mut self.report.calibration;
        if set.len() >= CALIBRATION_PERIODS_MAX || predicted.len() != self.costs.len() {
            return;
        }
        // The model's horizons ascend: the last is N_max, the reference.
        let Some(u_ref) = predicted.last().map(|c| c.u_radps) else {
            return;
        };
        for (i, c) in predicted.iter().enumerate() {
            let p = price(c, weights, remote_available);
            self.calib_input[i] = c.input_term(u_ref, weights);
            self.calib_rest[i] = p.rest;
            self.calib_eligible[i] = p.eligible(remote_available);
            self.calib_time[i] = self.actual[i].time_s;
        }
        if let Err(e) = set.push(
            &self.calib_input,
            &self.calib_rest,
            &self.calib_eligible,
            &self.costs,
            &self.calib_time,
        ) {
            tracing::debug!(error = %e, "audited period not kept for calibration");
        }
    }

    pub(super) fn report(&self) -> AuditReport {
        let horizons = &self.horizons;
        let mut r = self.report.clone();
        let regret = |cost: f64| {
            if r.cost_oracle > 0.0 {
                (cost - r.cost_oracle) / r.cost_oracle
            } else {
                0.0
            }
        };
        r.regret_fraction = regret(r.cost_allocator);
        if r.steps > 0 {
            r.constant_regret = horizons
                .iter()
                .zip(&self.cost_constant)
                .map(|(&h, &c)| (h, regret(c)))
                .collect();
        }
        r.prediction_rms = horizons
            .iter()
            .zip(&self.errors)
            .filter(|(_, e)| e.n > 0)
            .map(|(&h, e)| {
                let n = e.n as f64;
                PredictionError {
                    horizon: h,
                    n: e.n,
                    omega_dr_rms_radps: (e.dr2 / n).sqrt(),
                    omega_dl_rms_radps: (e.dl2 / n).sqrt(),
                    time_rms_s: (e.t2 / n).sqrt(),
                    time_mean_s: e.t / n,
                }
            })
            .collect();
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn horizons() -> Vec<Horizon> {
        [30, 100].map(|h| Horizon::new(h).unwrap()).to_vec()
    }

    /// c_ext = 5, τ = 30 ms, and the time term `c_T (T/τ)²` they give.
    fn weights() -> SelectionWeights {
        SelectionWeights {
            c_ext: 5.0,
            time_scale_s: 0.03,
            ..SelectionWeights::default()
        }
    }

    fn t(x: f64) -> f64 {
        50.0 * (x / 0.03) * (x / 0.03)
    }

    /// An oracle whose last solves gave N = 30 at `[2, 1]` in 6 ms (1.1 ms on the node) and
    /// N = 100 at `[3, 1]` in `t100_s` onboard, `r100_s` on the node.
    fn oracle(t100_s: f64, r100_s: f64) -> Oracle {
        let mut o = Oracle::new(&AgentConfig::default(), &horizons(), false).unwrap();
        o.actual = vec![
            Candidate {
                remote_time_s: Some(0.0011),
                ..Candidate::onboard(30, [2.0, 1.0], 0.006)
            },
            Candidate {
                remote_time_s: Some(r100_s),
                ..Candidate::onboard(100, [3.0, 1.0], t100_s)
            },
        ];
        o
    }

    /// The allocator's choice is scored where it ran; the oracle's at its cheaper fitting
    /// place. N = 100 went to the node, whose actual reply (21 ms) lands just over T_ext = 20 ms:
    /// it fits nowhere, but the run made a 21 ms remote solve, not a 1.2 s onboard one.
    #[test]
    fn a_remote_choice_over_the_budget_is_scored_as_the_remote_solve_it_was() {
        let w = weights();
        let score = |chosen: usize, placed: Placed| {
            let mut o = oracle(1.2, 0.021);
            let ran = Ran::Solved(placed);
            let best = o.score(&o.actual.clone(), chosen, chosen, &ran, &w, true);
            let n100 = o.report().constant_regret[&horizons()[1]];
            (best, o.report.cost_allocator, o.report.cost_oracle, n100)
        };
        // The oracle: N = 30 onboard, 10·(1 + 0) + t(6 ms).
        let oracle_cost = 10.0 + t(0.006);
        let (best, ours, o, n100) = score(1, Placed::Node);
        assert_eq!(best, Some(0));
        assert!((o - oracle_cost).abs() <= 1e-12 * oracle_cost);
        assert!((ours - (t(0.021) + 5.0)).abs() <= 1e-12 * ours, "{ours}");
        // Always N = 100 would have been the 21 ms remote solve too (its cheaper place, though
        // it fits nowhere), not the 1.2 s onboard one.
        let constant = (t(0.021) + 5.0 - oracle_cost) / oracle_cost;
        assert!(
            (n100 - constant).abs() <= 1e-12 * constant,
            "{n100} {constant}"
        );
        // Had it run onboard, it would be the 1.2 s solve and J_ext.
        let (_, ours, _, _) = score(1, Placed::Onboard);
        assert!((ours - (t(1.2) + 5.0)).abs() <= 1e-12 * ours, "{ours}");
        // Choosing the oracle's candidate where the oracle puts it scores zero regret.
        let (_, ours, o, _) = score(0, Placed::Onboard);
        assert_eq!(ours, o);
    }

    /// The choice is scored as the core ran it: a fallback at N = 30 after a request lost
    /// 25 ms pays N = 30's input term, the wait with its solve, and c_ext; a held input pays
    /// its own difference from N = 100's.
    #[test]
    fn a_fallback_and_a_held_input_are_scored_as_they_ran() {
        let w = weights();
        let mut o = oracle(0.4, 0.012);
        let predicted = o.actual.clone();
        // What one period adds to the allocator's sum.
        let mut cost_of = |applied: usize, ran: Ran| {
            let before = o.report.cost_allocator;
            o.score(&predicted, 1, applied, &ran, &w, true).unwrap();
            o.report.cost_allocator - before
        };
        let close = |got: f64, expected: f64| (got - expected).abs() <= 1e-9 * expected;
        let fallback = cost_of(0, Ran::Solved(Placed::AfterRemote { lost_s: 0.025 }));
        assert!(close(fallback, 10.0 + t(0.031) + 5.0), "{fallback}");
        // The same request without a fallback (strict remote): the held [1, 1] was applied.
        let held = cost_of(
            1,
            Ran::Held {
                omega_d: [1.0, 1.0],
                time_s: 0.025,
                remote: true,
            },
        );
        assert!(close(held, 10.0 * 4.0 + t(0.025) + 5.0), "{held}");
        // A late onboard solve: the held input after the whole solve, J_ext past T_ext.
        let late = cost_of(
            1,
            Ran::Held {
                omega_d: [3.0, 1.0],
                time_s: 0.05,
                remote: false,
            },
        );
        assert!(close(late, t(0.05) + 5.0), "{late}");
        let r = &o.report;
        assert_eq!((r.scored_fallbacks, r.scored_held, r.steps), (1, 2, 3));
    }
}
