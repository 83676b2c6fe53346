//! [`AllocatorPolicy`]: the GP allocator of 7.2 as a [`Policy`].
//!
//! Each period it predicts `(u_i, T_i)` for every horizon of its model (one GP per N and
//! output, [`atoc_allocator::model_file`]), and picks the horizon of eq. 7.2.1
//! ([`atoc_allocator::select`]). A candidate whose predicted onboard time reaches `T_ext`
//! goes to a compute node (`remote_placement`, paying `c_ext`); with no live node such a
//! candidate is chosen only when every candidate needs the node, and then it runs onboard.
//!
//! **Where.** Each candidate is also priced on the fastest live node
//! ([`atoc_allocator::select`]): its remote time is the node's measured transport (an EWMA of
//! round trip − node solve per node, [`crate::delay::DelayEstimator::best_link_s`]) plus the
//! node's solve, `T_i / cpu_factor` (the node is the machine the times were measured on). A
//! candidate goes to the node when that fits the budget `T_ext` and costs less than onboard
//! (Gu, Pezzutto, Schenato, Dey 2025): small horizons stay onboard, large ones leave on a
//! fast link and come back when the link slows. While no remote solve is chosen and the link
//! estimate is above the modeled transport, one period every `remote_probe_s` is priced at the
//! modeled transport (a probe), so a link that recovered is seen again.
//!
//! **Calibration.** When the model carries one (`meta.calibration`, fitted by `atoc
//! calibrate`) and `calibrated` is set, each candidate's predicted input term enters as
//! `s · term + b_i` ([`atoc_allocator::calibration`]): the predictions are weighed by what
//! they proved worth on audited runs. Each predicted time is raised to its horizon's floor
//! (the 1 % quantile of the audited solve times), so that a GP mean far below any time the
//! horizon took does not make a long solve look as if it fits onboard.
//!
//! With `audit = true` an oracle also solves every candidate each period and scores the
//! choice once the core reports how it ran ([`Policy::settle`]); with `apply = "oracle"` the
//! oracle's choice is the one applied (an upper bound on what better predictions could give).
//!
//! The allocator crate counts horizons as `u16`; they become [`Horizon`]s here, once, when
//! the model is loaded.

use atoc_allocator::calibration::InputCalibration;
use atoc_allocator::model_file::{AllocatorModel, Predictor};
use atoc_allocator::select::{Candidate, SelectionWeights, select_into};
use atoc_protocol::{Horizon, HorizonPrediction};

use super::audit::Oracle;
use super::builtin::invalid_model;
use super::choice::{Choice, Outcome, Placed, Policy, PolicyContext, Ran};
use super::report::AllocatorReport;
use crate::config::{AgentConfig, AllocatorApply, AllocatorConfig, PlacementMode};
use crate::error::ConfigError;

/// The GP allocator (module docs).
pub struct AllocatorPolicy {
    model: AllocatorModel,
    predictor: Predictor,
    /// The model's horizons, in the order of its predictions.
    horizons: Vec<Horizon>,
    weights: SelectionWeights,
    /// The model's input-term calibration, when it has one and `calibrated` is set.
    calibration: Option<InputCalibration>,
    remote_placement: PlacementMode,
    fallback_horizon: Horizon,
    predicted: Vec<Candidate>,
    costs: Vec<f64>,
    external: Vec<bool>,
    oracle: Option<Oracle>,
    apply_oracle: bool,
    report: AllocatorReport,
    cpu_factor: f64,
    /// The audited choice of the last decision, scored once the core says how it ran.
    pending: Option<Pending>,
    /// Simulated time of the last remote choice, and the probe period while none fits.
    last_remote_ns: Option<u64>,
    probe_ns: u64,
}

impl AllocatorPolicy {
    /// A policy from a loaded model; the model must have been trained for this agent's
    /// problem (NMPC settings, robot, CPU factor), or its predictions mean nothing here.
    pub fn new(model: AllocatorModel, cfg: &AgentConfig) -> Result<Self, ConfigError> {
        let a: &AllocatorConfig = &cfg.policy.allocator;
        a.validate_weights()?;
        let meta = &model.meta;
        // The problem's fingerprint, not the whole [nmpc]: a horizon bound or a time budget
        // does not change what the solver returns.
        if meta.ddr != cfg.ddr {
            return Err(invalid_model(
                "trained for another robot model than the agent's [ddr]: retrain".into(),
            ));
        }
        if meta.problem_fingerprint() != cfg.nmpc.problem_fingerprint(&cfg.ddr) {
            return Err(invalid_model(
                "trained for other NMPC settings than the agent's [nmpc]: retrain (atoc train)"
                    .into(),
            ));
        }
        if (meta.cpu_factor - cfg.cpu_factor).abs() > 1e-9 * cfg.cpu_factor {
            return Err(invalid_model(format!(
                "trained with cpu_factor {} but the agent runs with {}: its time \
                 predictions would be off by their ratio; retrain or set cpu_factor",
                meta.cpu_factor, cfg.cpu_factor
            )));
        }
        let horizons = meta
            .horizons
            .iter()
            .map(|&h| Horizon::new(h).ok_or_else(|| invalid_model("a horizon of 0".into())))
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(h) = horizons.iter().find(|h| h.steps() > cfg.nmpc.max_horizon) {
            return Err(invalid_model(format!(
                "horizon {h} exceeds nmpc.max_horizon {}",
                cfg.nmpc.max_horizon
            )));
        }
        let mut weights = a.weights.clone();
        if a.time_scale_from_model {
            let n_max = horizons.iter().copied().max().map_or(0, Horizon::get);
            let tau = model.mean_solve_time_s(n_max).unwrap_or(0.0);
            if !(tau.is_finite() && tau > 0.0) {
                return Err(invalid_model(format!(
                    "no positive mean N = {n_max} solve time in the model ({tau})"
                )));
            }
            weights.time_scale_s = tau;
        }
        let k = horizons.len();
        let apply_oracle = a.apply == AllocatorApply::Oracle;
        let oracle = if a.audit || apply_oracle {
            Some(Oracle::new(cfg, &horizons, apply_oracle)?)
        } else {
            None
        };
        let calibration = a.calibrated.then(|| meta.calibration.clone()).flatten();
        Ok(Self {
            calibration,
            predictor: model.predictor(),
            model,
            horizons,
            weights,
            remote_placement: a.remote_placement,
            fallback_horizon: cfg.policy.fixed_horizon()?,
            predicted: Vec::with_capacity(k),
            costs: vec![0.0; k],
            external: vec![false; k],
            oracle,
            apply_oracle,
            report: AllocatorReport::default(),
            cpu_factor: cfg.cpu_factor,
            pending: None,
            last_remote_ns: None,
            probe_ns: atoc_control::time::s_to_ns(cfg.remote_probe_s),
        })
    }

    /// Reads the model the configuration names (a file, or the built-in one).
    pub fn from_config(cfg: &AgentConfig) -> Result<Self, ConfigError> {
        Self::new(super::builtin::load_model(cfg)?, cfg)
    }

    /// The transport the remote candidates are priced with: the fastest live node's estimate,
    /// or (a probe, module docs) the modeled prior when the estimate is above it and no remote
    /// solve was chosen for `remote_probe_s`.
    ///
    /// The estimate only moves when a request goes out, so a probe must not wait for the
    /// estimate alone to pass the budget: after a slow spell the probes' fast replies bring it
    /// down by a factor (1 − α) each, and once it sits just under `T_ext`, link plus the
    /// node's solve is still over budget (or too dear to be chosen) and no request would ever
    /// refresh it.
    /// The second value says whether it is the probe's prior.
    fn link_s(&self, ctx: &PolicyContext<'_>) -> (Option<f64>, bool) {
        if ctx.live_nodes == 0 {
            return (None, false);
        }
        let Some(link) = ctx.delays.best_link_s() else {
            return (None, false);
        };
        let prior = ctx.delays.link_prior_s();
        let due = self
            .last_remote_ns
            .is_none_or(|t| ctx.stamp_ns.saturating_sub(t) >= self.probe_ns);
        if due && link > prior {
            return (Some(prior), true);
        }
        (Some(link), false)
    }

    fn fallback(&mut self) -> Choice {
        self.report.prediction_failures += 1;
        Choice {
            horizon: self.fallback_horizon,
            placement: PlacementMode::Onboard,
            predicted_time_s: None,
            predictions: Vec::new(),
            probe: false,
        }
    }
}

impl Policy for AllocatorPolicy {
    fn horizons(&self) -> &[Horizon] {
        &self.horizons
    }

    fn decide(&mut self, ctx: &PolicyContext<'_>) -> Choice {
        let x = ctx.features.input(self.model.meta.feature_set);
        tracing::trace!(features = ?x.as_slice(), "allocator input");
        if let Err(e) = self
            .predictor
            .predict(&self.model, x.as_slice(), &mut self.predicted)
        {
            tracing::warn!(error = %e, "allocator prediction failed; fallback horizon");
            return self.fallback();
        }
        if let Some(cal) = &self.calibration {
            for (i, (c, &b)) in self.predicted.iter_mut().zip(&cal.input_offset).enumerate() {
                c.input_scale = cal.input_scale;
                c.input_offset = b;
                c.time_s = cal.floor_time(i, c.time_s);
            }
        }
        let remote = ctx.live_nodes > 0;
        let (link_s, probing) = self.link_s(ctx);
        set_remote_times(&mut self.predicted, link_s, self.cpu_factor);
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
        tracing::trace!(costs = ?self.costs, "allocator costs");
        let predictions = self
            .horizons
            .iter()
            .zip(&self.predicted)
            .zip(&self.costs)
            .map(|((&horizon, c), &cost)| HorizonPrediction {
                horizon,
                omega_dr_radps: c.u_radps[0],
                omega_dl_radps: c.u_radps[1],
                time_s: c.time_s,
                cost,
            })
            .collect();
        let mut external = self.external[pick];
        self.pending = None;
        if let Some(o) = self.oracle.as_mut()
            && o.solve_all(ctx, link_s, self.cpu_factor)
        {
            self.pending = Some(Pending {
                pick,
                remote: external && remote,
                remote_available: remote,
            });
            if self.apply_oracle
                && let Some(best) = o.best(&self.weights, remote)
            {
                pick = best;
                external = o.external[best];
            }
        }
        let horizon = self.horizons[pick];
        let r = &mut self.report;
        r.decisions += 1;
        *r.choices.entry(horizon).or_default() += 1;
        r.external_choices += u64::from(external);
        let second = (ctx.stamp_ns / 1_000_000_000) as usize;
        if r.remote_by_second.len() <= second {
            r.remote_by_second.resize(second + 1, [0, 0]);
        }
        r.remote_by_second[second][0] += 1;
        if external && remote {
            self.last_remote_ns = Some(ctx.stamp_ns);
            *r.remote_choices.entry(horizon).or_default() += 1;
            r.remote_by_second[second][1] += 1;
        }
        Choice {
            horizon,
            placement: if external && remote {
                self.remote_placement
            } else {
                PlacementMode::Onboard
            },
            predicted_time_s: Some(self.predicted[pick].time_s),
            predictions,
            probe: probing && external && remote,
        }
    }

    /// Scores the audited choice as the core ran it. With the oracle's choice applied, the
    /// allocator's own did not run: it is priced where the policy placed it.
    fn settle(&mut self, outcome: &Outcome) {
        let (Some(p), Some(o)) = (self.pending.take(), self.oracle.as_mut()) else {
            return;
        };
        let as_planned = Ran::Solved(if p.remote {
            Placed::Node
        } else {
            Placed::Onboard
        });
        // The core applies only the policy's horizons (a fallback picks among them).
        let ran_as = (!self.apply_oracle)
            .then(|| self.horizons.iter().position(|&h| h == outcome.horizon))
            .flatten();
        let (applied, ran) = match ran_as {
            Some(i) => (i, outcome.ran),
            None => (p.pick, as_planned),
        };
        o.score(
            &self.predicted,
            p.pick,
            applied,
            &ran,
            &self.weights,
            p.remote_available,
        );
    }

    fn allocator_report(&self) -> Option<AllocatorReport> {
        let mut r = self.report.clone();
        r.audit = self.oracle.as_ref().map(Oracle::report);
        Some(r)
    }
}

/// An audited decision waiting for its outcome.
#[derive(Debug, Clone, Copy)]
struct Pending {
    pick: usize,
    /// Sent to a node by the policy.
    remote: bool,
    remote_available: bool,
}

/// Each candidate's remote time: `link_s` + its solve on the node, `T_i / cpu_factor` (`None`
/// without a live node).
pub(super) fn set_remote_times(cands: &mut [Candidate], link_s: Option<f64>, cpu_factor: f64) {
    for c in cands {
        c.remote_time_s = link_s.map(|l| l + c.time_s / cpu_factor);
    }
}
