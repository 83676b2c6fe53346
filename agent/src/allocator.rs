//! The GP allocator of 7.2 as a [`Policy`], and its audit against the oracle.
//!
//! Each period [`AllocatorPolicy`] predicts `(u_i, T_i)` for every horizon of its model
//! (one GP per N and output, [`atoc_allocator::model_file`]), and picks the horizon of
//! eq. 7.2.1 ([`atoc_allocator::select`]). A candidate whose predicted onboard time reaches
//! `T_ext` goes to a compute node (`remote_placement`, paying `c_ext`); with no live node
//! such a candidate is chosen only when every candidate needs the node, and then it runs
//! onboard.
//!
//! # The oracle
//! With `audit = true` the policy also solves every candidate horizon each period (onboard,
//! from ξ̃(t_k) and ξ̃_t as the GPs see them, each horizon warm-started from its own previous
//! solution), so it knows the actual `(u_i, T_i)` and the choice the cost 7.2.1 would make on
//! them: the oracle. It scores both choices with the actual values and reports the regret
//! `Σ_k (J_k(chosen) − J_k(oracle)) / Σ_k J_k(oracle)` and the prediction errors. With
//! `apply = "oracle"` the oracle's choice is the one applied (an upper bound on what better
//! predictions could give). The audit's solves are not timed into the run: they are extra
//! work done for the report only.

use std::collections::BTreeMap;

use atoc_allocator::model_file::{AllocatorModel, Predictor};
use atoc_allocator::select::{Candidate, SelectionWeights, select_into};
use atoc_control::DdrModel;
use atoc_nmpc::{Clock, NmpcSolver, WarmStart, shift_warm_start};
use atoc_protocol::HorizonPrediction;
use serde::{Deserialize, Serialize};

use crate::config::{AgentConfig, AllocatorApply, AllocatorConfig, PlacementMode};
use crate::delay::TimingModel;
use crate::error::ConfigError;
use crate::policy::{Choice, Policy, PolicyContext};
use crate::service::WallClock;

/// What the allocator did over a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AllocatorReport {
    /// Decisions made with the model.
    pub decisions: u64,
    /// Chosen horizons (allocator's choice) and how often.
    pub choices: BTreeMap<u16, u64>,
    /// Choices whose predicted time reached `T_ext` (sent to a node when one was live).
    pub external_choices: u64,
    /// Periods the model could not predict (bad features): the fallback horizon was used.
    pub prediction_failures: u64,
    pub audit: Option<AuditReport>,
}

/// The allocator scored against the oracle (module docs).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AuditReport {
    pub steps: u64,
    /// Whether the applied choice was the oracle's (`apply = "oracle"`).
    pub applied_oracle: bool,
    pub oracle_choices: BTreeMap<u16, u64>,
    /// Steps where the allocator chose the oracle's horizon.
    pub agreements: u64,
    /// Σ_k J_k of the allocator's choices, with actual (u, T).
    pub cost_allocator: f64,
    /// Σ_k J_k of the oracle's choices.
    pub cost_oracle: f64,
    /// (cost_allocator − cost_oracle) / cost_oracle.
    pub regret_fraction: f64,
    /// Per horizon: RMS of the predicted minus actual first input (both wheels) and time.
    pub prediction_rms: Vec<PredictionError>,
    /// Audit solves that failed (the step is then not scored).
    pub solver_errors: u64,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PredictionError {
    pub horizon: u16,
    pub n: u64,
    pub omega_dr_rms_radps: f64,
    pub omega_dl_rms_radps: f64,
    pub time_rms_s: f64,
    /// Mean actual time, to read the time error against \[s\].
    pub time_mean_s: f64,
}

#[derive(Debug, Clone, Default)]
struct ErrorSums {
    n: u64,
    dr2: f64,
    dl2: f64,
    t2: f64,
    t: f64,
}

/// Solves every candidate for real (module docs).
struct Oracle {
    solver: NmpcSolver,
    /// Previous solution per candidate (warm starts).
    prev: Vec<Option<Vec<f64>>>,
    warm: Vec<f64>,
    timing: TimingModel,
    clock: WallClock,
    actual: Vec<Candidate>,
    costs: Vec<f64>,
    external: Vec<bool>,
    errors: Vec<ErrorSums>,
    report: AuditReport,
}

impl Oracle {
    fn new(cfg: &AgentConfig, horizons: usize, apply: bool) -> Result<Self, ConfigError> {
        let model = DdrModel::new(cfg.ddr).map_err(|e| ConfigError::Invalid {
            field: "ddr",
            reason: e.to_string(),
        })?;
        let solver = NmpcSolver::new(model, cfg.nmpc).map_err(ConfigError::Nmpc)?;
        Ok(Self {
            solver,
            prev: vec![None; horizons],
            warm: Vec::with_capacity(2 * cfg.nmpc.max_horizon),
            timing: TimingModel::new(cfg),
            clock: WallClock::new(),
            actual: Vec::with_capacity(horizons),
            costs: vec![0.0; horizons],
            external: vec![false; horizons],
            errors: vec![ErrorSums::default(); horizons],
            report: AuditReport {
                applied_oracle: apply,
                ..AuditReport::default()
            },
        })
    }

    /// Solves every candidate; `false` when one failed (the step is not scored).
    fn solve_all(&mut self, ctx: &PolicyContext<'_>, horizons: &[u16]) -> bool {
        self.actual.clear();
        for (i, &h) in horizons.iter().enumerate() {
            let n = usize::from(h);
            let warm = match &self.prev[i] {
                Some(p) => {
                    self.warm.resize(2 * n, 0.0);
                    shift_warm_start(p, &mut self.warm);
                    WarmStart::Sequence(&self.warm)
                }
                None => WarmStart::Cold,
            };
            let t0 = self.clock.now_s();
            let sol = match self
                .solver
                .solve(ctx.agent, ctx.target, n, warm, &self.clock)
            {
                Ok(s) => s,
                Err(e) => {
                    tracing::debug!(error = %e, horizon = h, "audit solve failed");
                    self.report.solver_errors += 1;
                    self.prev[i] = None;
                    return false;
                }
            };
            let measured_s = self.clock.now_s() - t0;
            let time_s = self.timing.onboard_s(measured_s, n, sol.status.iterations);
            self.actual.push(Candidate {
                horizon: h,
                u_radps: sol.first_input(),
                time_s,
            });
            self.prev[i] = Some(sol.inputs);
        }
        true
    }

    /// Scores `chosen` (an index into the candidates) against the oracle; returns the
    /// oracle's index.
    fn score(
        &mut self,
        predicted: &[Candidate],
        chosen: usize,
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
        let r = &mut self.report;
        r.steps += 1;
        *r.oracle_choices
            .entry(self.actual[best].horizon)
            .or_default() += 1;
        r.agreements += u64::from(best == chosen);
        r.cost_allocator += self.costs[chosen];
        r.cost_oracle += self.costs[best];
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

    fn report(&self, horizons: &[u16]) -> AuditReport {
        let mut r = self.report.clone();
        r.regret_fraction = if r.cost_oracle > 0.0 {
            (r.cost_allocator - r.cost_oracle) / r.cost_oracle
        } else {
            0.0
        };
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

/// The GP allocator (module docs).
pub struct AllocatorPolicy {
    model: AllocatorModel,
    predictor: Predictor,
    horizons: Vec<u16>,
    weights: SelectionWeights,
    remote_placement: PlacementMode,
    fallback_horizon: usize,
    predicted: Vec<Candidate>,
    costs: Vec<f64>,
    external: Vec<bool>,
    oracle: Option<Oracle>,
    apply_oracle: bool,
    report: AllocatorReport,
}

impl AllocatorPolicy {
    /// A policy from a loaded model; the model must have been trained for this agent's
    /// problem (NMPC settings, robot, CPU factor), or its predictions mean nothing here.
    pub fn new(model: AllocatorModel, cfg: &AgentConfig) -> Result<Self, ConfigError> {
        let a: &AllocatorConfig = &cfg.policy.allocator;
        let invalid = |field, reason: String| ConfigError::Invalid { field, reason };
        a.weights
            .validate()
            .map_err(|e| invalid("policy.allocator.weights", e.to_string()))?;
        let meta = &model.meta;
        if meta.nmpc != cfg.nmpc {
            return Err(invalid(
                "policy.allocator.model",
                "trained for other NMPC settings than the agent's [nmpc]: retrain (atoc train)"
                    .into(),
            ));
        }
        if meta.ddr != cfg.ddr {
            return Err(invalid(
                "policy.allocator.model",
                "trained for another robot model than the agent's [ddr]: retrain".into(),
            ));
        }
        if (meta.cpu_factor - cfg.cpu_factor).abs() > 1e-9 * cfg.cpu_factor {
            return Err(invalid(
                "policy.allocator.model",
                format!(
                    "trained with cpu_factor {} but the agent runs with {}: its time \
                     predictions would be off by their ratio; retrain or set cpu_factor",
                    meta.cpu_factor, cfg.cpu_factor
                ),
            ));
        }
        let horizons = meta.horizons.clone();
        if let Some(&h) = horizons
            .iter()
            .find(|&&h| usize::from(h) > cfg.nmpc.max_horizon)
        {
            return Err(invalid(
                "policy.allocator.model",
                format!(
                    "horizon {h} exceeds nmpc.max_horizon {}",
                    cfg.nmpc.max_horizon
                ),
            ));
        }
        let mut weights = a.weights.clone();
        if a.time_scale_from_model {
            let n_max = horizons.iter().copied().max().unwrap_or(0);
            let tau = model.mean_solve_time_s(n_max).unwrap_or(0.0);
            if !(tau.is_finite() && tau > 0.0) {
                return Err(invalid(
                    "policy.allocator.model",
                    format!("no positive mean N = {n_max} solve time in the model ({tau})"),
                ));
            }
            weights.time_scale_s = tau;
        }
        let k = horizons.len();
        let apply_oracle = a.apply == AllocatorApply::Oracle;
        let oracle = if a.audit || apply_oracle {
            Some(Oracle::new(cfg, k, apply_oracle)?)
        } else {
            None
        };
        Ok(Self {
            predictor: model.predictor(),
            model,
            horizons,
            weights,
            remote_placement: a.remote_placement,
            fallback_horizon: cfg.policy.horizon,
            predicted: Vec::with_capacity(k),
            costs: vec![0.0; k],
            external: vec![false; k],
            oracle,
            apply_oracle,
            report: AllocatorReport::default(),
        })
    }

    /// Reads the model file named in the configuration.
    pub fn from_config(cfg: &AgentConfig) -> Result<Self, ConfigError> {
        let path = &cfg.policy.allocator.model;
        let bytes = std::fs::read(path).map_err(|e| ConfigError::Invalid {
            field: "policy.allocator.model",
            reason: format!("reading {path}: {e} (make one with `atoc train`)"),
        })?;
        let model = AllocatorModel::from_bytes(&bytes).map_err(|e| ConfigError::Invalid {
            field: "policy.allocator.model",
            reason: format!("{path}: {e}"),
        })?;
        Self::new(model, cfg)
    }

    fn fallback(&mut self) -> Choice {
        self.report.prediction_failures += 1;
        Choice {
            horizon: self.fallback_horizon,
            placement: PlacementMode::Local,
            predicted_time_s: None,
            predictions: Vec::new(),
        }
    }
}

impl Policy for AllocatorPolicy {
    fn decide(&mut self, ctx: &PolicyContext<'_>) -> Choice {
        let x = ctx.features.input(self.model.meta.feature_set);
        if let Err(e) = self
            .predictor
            .predict(&self.model, x.as_slice(), &mut self.predicted)
        {
            tracing::warn!(error = %e, "allocator prediction failed; fallback horizon");
            return self.fallback();
        }
        let remote = ctx.live_nodes > 0;
        let Ok(mut pick) = select_into(
            &self.predicted,
            &self.weights,
            remote,
            &mut self.costs,
            &mut self.external,
        ) else {
            tracing::warn!("allocator selection failed; fallback horizon");
            return self.fallback();
        };
        let predictions = self
            .predicted
            .iter()
            .zip(&self.costs)
            .map(|(c, &cost)| HorizonPrediction {
                horizon: c.horizon,
                omega_dr_radps: c.u_radps[0],
                omega_dl_radps: c.u_radps[1],
                time_s: c.time_s,
                cost,
            })
            .collect();
        let mut external = self.external[pick];
        if let Some(o) = self.oracle.as_mut()
            && o.solve_all(ctx, &self.horizons)
            && let Some(best) = o.score(&self.predicted, pick, &self.weights, remote)
            && self.apply_oracle
        {
            pick = best;
            external = o.external[best];
        }
        let r = &mut self.report;
        r.decisions += 1;
        *r.choices.entry(self.horizons[pick]).or_default() += 1;
        r.external_choices += u64::from(external);
        Choice {
            horizon: usize::from(self.horizons[pick]),
            placement: if external && remote {
                self.remote_placement
            } else {
                PlacementMode::Local
            },
            predicted_time_s: Some(self.predicted[pick].time_s),
            predictions,
        }
    }

    fn allocator_report(&self) -> Option<AllocatorReport> {
        let mut r = self.report.clone();
        r.audit = self.oracle.as_ref().map(|o| o.report(&self.horizons));
        Some(r)
    }
}
