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
//! `Σ_k (J_k(chosen) − J_k(oracle)) / Σ_k J_k(oracle)`, and the prediction errors. Its solves
//! are not timed into the run: they are extra work done for the report only.

use atoc_allocator::calibration::CalibrationSet;
use atoc_allocator::select::{Candidate, SelectionWeights, price, price_as_placed, select_into};
use atoc_bus::MonotonicClock;
use atoc_control::DdrModel;
use atoc_nmpc::{Clock, NmpcSolver, WarmStart};
use atoc_protocol::Horizon;

use super::choice::PolicyContext;
use super::report::{AuditReport, PredictionError};
use crate::config::AgentConfig;
use crate::delay::TimingModel;
use crate::error::ConfigError;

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
        horizons: usize,
        apply: bool,
    ) -> Result<Self, ConfigError> {
        let model = DdrModel::new(cfg.ddr).map_err(|e| ConfigError::Invalid {
            field: "ddr",
            reason: e.to_string(),
        })?;
        let solver = NmpcSolver::new(model, cfg.nmpc).map_err(ConfigError::Nmpc)?;
        Ok(Self {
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
        horizons: &[Horizon],
        link_s: Option<f64>,
        cpu_factor: f64,
    ) -> bool {
        self.actual.clear();
        let ts_ns = atoc_control::time::s_to_ns(ctx.ts_s);
        for &h in horizons {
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

    /// Scores `chosen` (an index into the candidates `horizons`, sent to a node when
    /// `chosen_remote`) against the oracle; returns the oracle's index.
    ///
    /// The oracle's candidates are priced at their cheaper place that fits (eq. 7.2.1 on the
    /// actual values). The allocator's choice is priced where it was placed
    /// ([`price_as_placed`]): a remote solve whose actual time lands just over `T_ext` is still
    /// the remote solve the run made, not the onboard solve of many times its length that
    /// `price` assumes for a candidate that fits nowhere.
    pub(super) fn score(
        &mut self,
        horizons: &[Horizon],
        predicted: &[Candidate],
        chosen: usize,
        chosen_remote: bool,
        weights: &SelectionWeights,
        remote_available: bool,
    ) -> Option<usize> {
        let best = select_into(
            &self.actual,
            weights,
            remote_available,
            &mut self.costs,
            &mut self.external,
        )
        .ok()?;
        let u_ref = self.actual.iter().max_by_key(|a| a.horizon)?.u_radps;
        let ours = &self.actual[chosen];
        let cost_chosen =
            ours.input_term(u_ref, weights) + price_as_placed(ours, weights, chosen_remote);
        tracing::trace!(
            chosen = horizons[chosen].get(),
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
        *r.oracle_choices.entry(horizons[best]).or_default() += 1;
        r.agreements += u64::from(best == chosen);
        r.cost_allocator += cost_chosen;
        r.cost_oracle += self.costs[best];
        for (sum, c) in self.cost_constant.iter_mut().zip(&self.costs) {
            *sum += c;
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

    pub(super) fn report(&self, horizons: &[Horizon]) -> AuditReport {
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

    /// The allocator's choice is scored where it ran; the oracle's at its cheaper fitting
    /// place. N = 100 went to the node, whose actual reply (21 ms) lands just over T_ext = 20 ms:
    /// it fits nowhere, but the run made a 21 ms remote solve, not a 1.2 s onboard one.
    #[test]
    fn a_remote_choice_over_the_budget_is_scored_as_the_remote_solve_it_was() {
        let cfg = AgentConfig::default();
        let w = SelectionWeights {
            c_ext: 5.0,
            time_scale_s: 0.03,
            ..SelectionWeights::default()
        };
        let t = |x: f64| 50.0 * (x / 0.03) * (x / 0.03);
        let score = |chosen: usize, chosen_remote: bool| {
            let mut o = Oracle::new(&cfg, 2, false).unwrap();
            o.actual = vec![
                Candidate {
                    remote_time_s: Some(0.0011),
                    ..Candidate::onboard(30, [2.0, 1.0], 0.006)
                },
                Candidate {
                    remote_time_s: Some(0.021),
                    ..Candidate::onboard(100, [3.0, 1.0], 1.2)
                },
            ];
            let best = o.score(
                &horizons(),
                &o.actual.clone(),
                chosen,
                chosen_remote,
                &w,
                true,
            );
            (best, o.report.cost_allocator, o.report.cost_oracle)
        };
        // The oracle: N = 30 onboard, 10·(1 + 0) + t(6 ms).
        let oracle = 10.0 + t(0.006);
        let (best, ours, o) = score(1, true);
        assert_eq!(best, Some(0));
        assert!((o - oracle).abs() <= 1e-12 * oracle);
        assert!((ours - (t(0.021) + 5.0)).abs() <= 1e-12 * ours, "{ours}");
        // Had it run onboard, it would be the 1.2 s solve and J_ext.
        let (_, ours, _) = score(1, false);
        assert!((ours - (t(1.2) + 5.0)).abs() <= 1e-12 * ours, "{ours}");
        // Choosing the oracle's candidate where the oracle puts it scores zero regret.
        let (_, ours, o) = score(0, false);
        assert_eq!(ours, o);
    }
}
