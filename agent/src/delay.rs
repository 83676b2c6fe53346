//! Delay compensation and compute-time accounting.
//!
//! A command computed at tick t_k takes effect at `t_k + d`, d = compute + transport time.
//! Solving from ξ̃(t_k) would optimise a start the robot has already left; the agent solves
//! instead from the state predicted at `t_k + d̂`, d̂ a running estimate of d:
//!
//! ```text
//! ξ̂(t_k + d̂) = ξ̃(t_k) integrated by the nominal DdrModel (5.1.2) under the set-points in
//!              force over [t_k, t_k + d̂] (the previous command, [`CommandSchedule`])
//! ξ̂_t(t_k + d̂) = the unicycle (3.1.1) at constant (ṽ_t, ω̃_t) from the camera stamp, in closed
//!              form ([`atoc_control::unicycle::exact_motion`])
//! ```
//!
//! d̂ is an exponentially weighted mean of the delays seen for the same placement (onboard or
//! remote) and horizon, `d̂ ← (1 − α) d̂ + α d`, α = `delay_smoothing`; before the first
//! sample it is the [`crate::ModeledTiming`] prediction at `nominal_iterations`. It is capped
//! below T_s: a command that would apply after the next tick is not applied at all.
//!
//! **Per-node links.** The allocator places a solve from the measured round trip to each live
//! node: [`DelayEstimator::record_link`] folds every reply's transport (round trip − the node's
//! solve; a request not back by its deadline counts as the time waited) into an EWMA per node,
//! and [`DelayEstimator::best_link_s`] gives the fastest live one.
//!
//! **Injected link delay** ([`LinkDelay`]): an extra round-trip delay on every remote request,
//! a step schedule in simulated time. Measured timing waits it for real in the remote client
//! ([`crate::remote::request`]); modeled timing adds it to the modeled transport.

use std::collections::HashMap;
use std::hash::Hash;

use atoc_control::time::{ns_to_s, s_to_ns};
use atoc_control::{DdrModel, DdrState, ModelError, WheelInput, unicycle};
use atoc_nmpc::TargetState;
use atoc_protocol::{Horizon, Id};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::config::{AgentConfig, ModeledTiming, TimingMode};
use crate::error::ConfigError;
use crate::estimate::{CommandSchedule, TargetEstimate};

/// Running delay estimates per horizon, onboard and remote. Remote delays are pooled over
/// the nodes: the node is picked after the plan, so the plan cannot use a per-node estimate.
#[derive(Debug, Clone)]
pub struct DelayEstimator {
    alpha: f64,
    cpu_factor: f64,
    modeled: ModeledTiming,
    ts_s: f64,
    onboard: HashMap<Horizon, f64>,
    remote: HashMap<Horizon, f64>,
    /// Transport (round trip − node solve) per node \[s\].
    links: HashMap<Id, f64>,
    live: Vec<Id>,
}

impl DelayEstimator {
    pub fn new(cfg: &AgentConfig) -> Self {
        Self {
            alpha: cfg.delay_smoothing,
            cpu_factor: cfg.cpu_factor,
            modeled: cfg.modeled,
            ts_s: cfg.ts_s,
            onboard: HashMap::new(),
            remote: HashMap::new(),
            links: HashMap::new(),
            live: Vec::new(),
        }
    }

    /// The compute nodes alive now (the candidates of [`Self::best_link_s`]).
    pub fn set_live(&mut self, ids: &[Id]) {
        self.live.clear();
        self.live.extend_from_slice(ids);
    }

    /// Folds in one transport time to `node` (round trip − node solve, or the time waited for
    /// a reply that did not come) \[s\].
    pub fn record_link(&mut self, node: &Id, transport_s: f64) {
        fold(&mut self.links, self.alpha, node.clone(), transport_s);
    }

    /// As [`Self::record_link`] for a reply that missed its deadline (or never came): the
    /// link is at least that slow now, so the estimate jumps to `transport_s` at once instead
    /// of creeping toward it (an EWMA at α = 0.2 would send five more requests into a link
    /// that just slowed past the budget).
    pub fn record_link_late(&mut self, node: &Id, transport_s: f64) {
        fold(&mut self.links, self.alpha, node.clone(), transport_s);
        if let Some(m) = self.links.get_mut(node)
            && transport_s.is_finite()
        {
            *m = m.max(transport_s);
        }
    }

    /// The running transport estimate of `node`; before any sample, the modeled transport.
    pub fn link_s(&self, node: &Id) -> f64 {
        self.links
            .get(node)
            .copied()
            .unwrap_or(self.modeled.transport_s)
    }

    /// The transport before any sample (the modeled one) \[s\].
    pub fn link_prior_s(&self) -> f64 {
        self.modeled.transport_s
    }

    /// The fastest live node's transport estimate; `None` without a live node.
    pub fn best_link_s(&self) -> Option<f64> {
        self.live.iter().map(|id| self.link_s(id)).reduce(f64::min)
    }

    /// The live node with the smallest transport estimate (ties: the first in `live` order).
    pub fn fastest_live(&self) -> Option<&Id> {
        self.live
            .iter()
            .min_by(|a, b| self.link_s(a).total_cmp(&self.link_s(b)))
    }

    /// The onboard prior before any sample: the modeled time at the nominal iteration count.
    pub fn onboard_prior_s(&self, horizon: Horizon) -> f64 {
        self.cpu_factor * self.nominal_solve_s(horizon)
    }

    /// The remote prior: the modeled node solve plus the modeled transport.
    pub fn remote_prior_s(&self, horizon: Horizon) -> f64 {
        self.nominal_solve_s(horizon) + self.modeled.transport_s
    }

    /// d̂ of an onboard solve with `horizon`, in `[0, T_s)`.
    pub fn expected_onboard_s(&self, horizon: Horizon) -> f64 {
        let prior = || self.onboard_prior_s(horizon);
        self.capped(self.onboard.get(&horizon).copied().unwrap_or_else(prior))
    }

    /// d̂ of a remote solve with `horizon` (request to usable reply), in `[0, T_s)`.
    pub fn expected_remote_s(&self, horizon: Horizon) -> f64 {
        let prior = || self.remote_prior_s(horizon);
        self.capped(self.remote.get(&horizon).copied().unwrap_or_else(prior))
    }

    /// The running remote delay estimate, not capped (what the link really gives) \[s\].
    pub fn remote_mean_s(&self, horizon: Horizon) -> f64 {
        let prior = || self.remote_prior_s(horizon);
        self.remote.get(&horizon).copied().unwrap_or_else(prior)
    }

    /// Folds in one observed onboard delay.
    pub fn record_onboard(&mut self, horizon: Horizon, delay_s: f64) {
        fold(&mut self.onboard, self.alpha, horizon, delay_s);
    }

    /// Folds in one observed remote delay.
    pub fn record_remote(&mut self, horizon: Horizon, delay_s: f64) {
        fold(&mut self.remote, self.alpha, horizon, delay_s);
    }

    fn nominal_solve_s(&self, horizon: Horizon) -> f64 {
        self.modeled
            .solve_s(horizon, self.modeled.nominal_iterations)
    }

    /// `d` held to `[0, T_s)`: a command ready at T_s would apply after the next tick.
    pub(crate) fn capped(&self, d: f64) -> f64 {
        d.clamp(0.0, self.ts_s * (1.0 - 1e-9))
    }
}

/// `d̂ ← (1 − α) d̂ + α d`; the first sample is taken as is, a non-finite or negative one is
/// ignored.
fn fold<K: Hash + Eq>(means: &mut HashMap<K, f64>, alpha: f64, key: K, delay_s: f64) {
    if !(delay_s.is_finite() && delay_s >= 0.0) {
        return;
    }
    means
        .entry(key)
        .and_modify(|m| *m = (1.0 - alpha) * *m + alpha * delay_s)
        .or_insert(delay_s);
}

/// Compute time of one solve, per the configured [`TimingMode`].
#[derive(Debug, Clone, Copy)]
pub struct TimingModel {
    pub mode: TimingMode,
    pub cpu_factor: f64,
    pub modeled: ModeledTiming,
    /// The injected link delay in force this period ([`LinkDelay`]) \[s\]: modeled timing adds
    /// it to the transport (measured timing has waited it for real).
    pub link_extra_s: f64,
}

impl TimingModel {
    pub fn new(cfg: &AgentConfig) -> Self {
        Self {
            mode: cfg.timing,
            cpu_factor: cfg.cpu_factor,
            modeled: cfg.modeled,
            link_extra_s: 0.0,
        }
    }

    /// Onboard: measured × cpu_factor, or the modeled time × cpu_factor.
    pub fn onboard_s(&self, measured_s: f64, horizon: Horizon, iterations: u32) -> f64 {
        let base = match self.mode {
            TimingMode::Measured => measured_s.max(0.0),
            TimingMode::Modeled => self.modeled.solve_s(horizon, iterations),
        };
        self.cpu_factor * base
    }

    /// Node solve time: as the node reports it, or modeled.
    pub fn node_solve_s(&self, reported_s: f64, horizon: Horizon, iterations: u32) -> f64 {
        match self.mode {
            TimingMode::Measured => reported_s.max(0.0),
            TimingMode::Modeled => self.modeled.solve_s(horizon, iterations),
        }
    }

    /// Request to usable reply: the node's solve plus the transport (measured: the round
    /// trip's excess over the reported solve; modeled: `transport_s`).
    pub fn remote_s(
        &self,
        round_trip_s: f64,
        reported_s: f64,
        horizon: Horizon,
        iterations: u32,
    ) -> f64 {
        match self.mode {
            TimingMode::Measured => round_trip_s.max(reported_s).max(0.0),
            TimingMode::Modeled => {
                self.modeled.solve_s(horizon, iterations)
                    + self.modeled.transport_s
                    + self.link_extra_s
            }
        }
    }

    /// Time lost on a remote attempt that gave nothing usable (before an onboard fallback):
    /// measured, the wall time waited; modeled, the deadline for a missing reply and one
    /// transport for an answer.
    pub fn lost_s(&self, waited_s: f64, answered: bool, deadline_s: f64) -> f64 {
        match self.mode {
            TimingMode::Measured => waited_s.max(0.0),
            TimingMode::Modeled if answered => self.modeled.transport_s,
            TimingMode::Modeled => deadline_s,
        }
    }
}

/// An injected round-trip delay on remote requests (see the module docs): `schedule` is a
/// list of `[from_s, extra_s]` steps in simulated time, ascending; before the first step it
/// is 0. `schedule = [[0, 0], [30, 0.03]]`: a fast link that slows by 30 ms at t = 30 s.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkDelay {
    pub schedule: Vec<[f64; 2]>,
}

impl LinkDelay {
    /// Finite, non-negative, `from_s` strictly ascending.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |reason: String| ConfigError::Invalid {
            field: "link_delay.schedule",
            reason,
        };
        for (i, [from, extra]) in self.schedule.iter().enumerate() {
            if !(from.is_finite() && *from >= 0.0 && extra.is_finite() && *extra >= 0.0) {
                return Err(bad(format!(
                    "step {i}: [{from}, {extra}] (need finite values ≥ 0)"
                )));
            }
            if i > 0 && *from <= self.schedule[i - 1][0] {
                return Err(bad(format!(
                    "step {i}: from_s {from} not after the previous one"
                )));
            }
        }
        Ok(())
    }

    /// The extra round-trip delay at simulated time `t_ns` \[s\].
    pub fn extra_s_at(&self, t_ns: u64) -> f64 {
        let t = ns_to_s(t_ns);
        self.schedule
            .iter()
            .take_while(|[from, _]| *from <= t)
            .last()
            .map_or(0.0, |[_, extra]| *extra)
    }
}

/// A named onboard processor: the `cpu_factor` it stands for (`[agent] cpu_profile`).
///
/// - `pi4` (5): a Raspberry-Pi-4-class core (Cortex-A72, 1.5 GHz) against this machine's x86
///   core; an assumption, as `cpu_factor = 5` always was.
/// - `slow-sbc` (60): a slow single-board or microcontroller-class core (a Pi Zero's ARM1176
///   at 1 GHz, or a Cortex-M7 with a double-precision FPU), where even the N = 100 solve no
///   longer fits half a period. The factor is set from solve times measured here so that the
///   onboard N = 100 closed-loop solve takes more than T_s/2 = 20 ms: docs/allocator.md.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CpuProfile {
    Pi4,
    SlowSbc,
}

impl CpuProfile {
    pub const fn cpu_factor(self) -> f64 {
        match self {
            CpuProfile::Pi4 => 5.0,
            CpuProfile::SlowSbc => 60.0,
        }
    }

    /// The allocator's offload penalty c_ext on this processor (7.2.1). `pi4`: Table 8.4's
    /// 200, where the N_max solve fits half a period and a node is never worth it. `slow-sbc`:
    /// 5, about the input term of a 0.7 rad/s error on one wheel: an offload pays when every
    /// horizon that fits onboard loses more than that against N_max.
    pub const fn c_ext(self) -> f64 {
        match self {
            CpuProfile::Pi4 => 200.0,
            CpuProfile::SlowSbc => 5.0,
        }
    }

    pub const fn name(self) -> &'static str {
        match self {
            CpuProfile::Pi4 => "pi4",
            CpuProfile::SlowSbc => "slow-sbc",
        }
    }
}

impl std::str::FromStr for CpuProfile {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, ConfigError> {
        match s {
            "pi4" => Ok(CpuProfile::Pi4),
            "slow-sbc" => Ok(CpuProfile::SlowSbc),
            _ => Err(ConfigError::Invalid {
                field: "cpu_profile",
                reason: format!("{s:?} is not pi4 or slow-sbc"),
            }),
        }
    }
}

/// Longest RK4 substep of the delay prediction \[s\]. A single step of a whole delay (up to
/// T_s) would carry RK4's error on the fast wheel modes (|hλ| up to 2: percent-level); 1 ms
/// substeps (|hλ| ≤ 0.054) make it negligible for a few dozen derivative evaluations.
pub const PREDICTION_SUBSTEP_S: f64 = 1e-3;

/// ξ̂(t0 + dt): the nominal model from `x` at `t0_ns` under the set-points `schedule` has in
/// force, switching at their effective times (RK4 in substeps of at most
/// [`PREDICTION_SUBSTEP_S`]).
pub fn predict_agent(
    model: &DdrModel,
    schedule: &CommandSchedule,
    x: &DdrState,
    t0_ns: u64,
    dt_s: f64,
) -> Result<DdrState, ModelError> {
    let dt_ns = s_to_ns(dt_s);
    let mut xk = *x;
    let mut result = Ok(());
    schedule.for_each_piece(t0_ns, t0_ns + dt_ns, |a, b, u| {
        if result.is_err() {
            return;
        }
        let dt = ns_to_s(b - a);
        match model.step_within(&xk, &WheelInput::from(u), dt, PREDICTION_SUBSTEP_S) {
            Ok(next) => xk = next,
            Err(e) => result = Err(e),
        }
    });
    result.map(|()| xk)
}

/// ξ̂(t_k + d) and ξ̂_t(t_k + d): the agent by [`predict_agent`] (ξ̃(t_k) itself if that
/// fails, logged), the target by [`predict_target`] from its camera stamp.
pub fn compensate(
    model: &DdrModel,
    schedule: &CommandSchedule,
    state: &DdrState,
    target: &TargetEstimate,
    t_k: u64,
    d_s: f64,
) -> (DdrState, TargetState) {
    let x = predict_agent(model, schedule, state, t_k, d_s).unwrap_or_else(|e| {
        tracing::warn!(error = %e, "delay compensation failed; solving from ξ̃(t_k)");
        *state
    });
    let t_apply = t_k + s_to_ns(d_s);
    let dt_target = (t_apply as f64 - target.stamp_ns as f64) * 1e-9;
    (x, predict_target(&target.target, dt_target))
}

/// ξ̂_t after `dt_s` at constant `(v_t, ω_t)` (3.1.1, closed form); `dt_s ≤ 0` returns it as is.
pub fn predict_target(target: &TargetState, dt_s: f64) -> TargetState {
    if dt_s.is_nan() || dt_s <= 0.0 {
        return *target;
    }
    let p = Vector3::new(target.x_m, target.y_m, target.theta_rad);
    let q = unicycle::exact_motion(&p, target.v_mps, target.omega_radps, dt_s);
    TargetState {
        x_m: q[0],
        y_m: q[1],
        theta_rad: q[2],
        ..*target
    }
}
