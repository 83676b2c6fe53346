//! [`AgentConfig`]: the agent's TOML (serde, unknown fields refused, documented defaults).

use atoc_allocator::select::SelectionWeights;
use atoc_control::check::{non_negative, positive};
use atoc_control::{DdrParams, ObserverConfig};
use atoc_nmpc::NmpcConfig;
use atoc_protocol::{ClockMode, Horizon, Id};
use serde::{Deserialize, Serialize};

use crate::delay::{CpuProfile, LinkDelay};
use crate::error::ConfigError;

/// Where the policy plans the NMPC solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlacementMode {
    /// Onboard only (`local` is read as this too).
    #[serde(alias = "local")]
    Onboard,
    /// On a compute node only: when the node fails (no node, timeout, `Busy`, `Rejected`, a
    /// late or malformed reply) the agent does not solve onboard; it applies the next element
    /// of its last sequence (a processor too small to solve at all).
    Remote,
    /// On a compute node; when it fails, solve onboard.
    RemoteWithFallback,
}

impl PlacementMode {
    pub fn is_remote(self) -> bool {
        !matches!(self, PlacementMode::Onboard)
    }
}

impl std::str::FromStr for PlacementMode {
    type Err = ConfigError;
    /// `onboard` (or `local`), `remote`, `remote_with_fallback` (or `remote-with-fallback`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "onboard" | "local" => Ok(PlacementMode::Onboard),
            "remote" => Ok(PlacementMode::Remote),
            "remote_with_fallback" | "remote-with-fallback" => {
                Ok(PlacementMode::RemoteWithFallback)
            }
            _ => Err(ConfigError::Invalid {
                field: "policy.placement",
                reason: format!("{s:?} is not onboard, remote or remote_with_fallback"),
            }),
        }
    }
}

/// How compute time enters simulated time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimingMode {
    /// Measured wall time: onboard solve × `cpu_factor`; remote = the node's solve time plus
    /// the measured transport. Realistic, not reproducible.
    Measured,
    /// A deterministic function of (N, iterations) ([`ModeledTiming`]): the same seed gives
    /// the same lockstep run, bit for bit.
    Modeled,
}

/// Which policy chooses N and the placement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyKind {
    /// `horizon` and `placement`, every period.
    Fixed,
    /// The GP allocator of 7.2.1 (`[policy.allocator]`).
    Allocator,
}

/// Which choice the allocator applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AllocatorApply {
    /// Its own (the GP predictions).
    Allocator,
    /// The oracle's: every horizon solved for real, then eq. 7.2.1 on the actual values.
    Oracle,
}

/// The GP allocator (thesis 7.2, Table 8.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AllocatorConfig {
    /// Model file written by `atoc train`.
    pub model: String,
    /// C_u, c_T, c_ext, T_ext and the time unit τ of eq. 7.2.1 (defaults: Table 8.4, T_ext =
    /// T_s/2; see `atoc_allocator::select`).
    pub weights: SelectionWeights,
    /// τ = the model's mean N_max solve time in its training data (overrides
    /// `weights.time_scale_s`). The thesis's Matlab N = 100 solves took about a second, its
    /// time unit, so `c_T T²` weighed about `c_T` for N_max against the input term; measuring
    /// times in this system's N_max time keeps that balance on any processor.
    pub time_scale_from_model: bool,
    /// Apply the model's input-term calibration when it has one (`meta.calibration`, fitted
    /// by `atoc calibrate`; `atoc_allocator::calibration`); `false`: eq. 7.2.1 as written.
    pub calibrated: bool,
    /// Placement of a choice whose predicted onboard time reaches T_ext.
    pub remote_placement: PlacementMode,
    /// Also solve every horizon each period and score the choice against the oracle.
    pub audit: bool,
    pub apply: AllocatorApply,
}

impl AllocatorConfig {
    /// `weights` checked (by [`AgentConfig::validate`] and by the allocator policy itself).
    pub(crate) fn validate_weights(&self) -> Result<(), ConfigError> {
        self.weights.validate().map_err(|e| ConfigError::Invalid {
            field: "policy.allocator.weights",
            reason: e.to_string(),
        })
    }
}

impl Default for AllocatorConfig {
    fn default() -> Self {
        Self {
            model: "allocator-model.json".into(),
            weights: SelectionWeights::default(),
            time_scale_from_model: true,
            calibrated: true,
            remote_placement: PlacementMode::RemoteWithFallback,
            audit: false,
            apply: AllocatorApply::Allocator,
        }
    }
}

/// The policy: fixed, or the GP allocator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicyConfig {
    pub kind: PolicyKind,
    /// Horizon N of the fixed policy, and the allocator's fallback when it cannot predict
    /// (default 30, one of the thesis set 7.1.1).
    pub horizon: usize,
    /// Placement of the fixed policy.
    pub placement: PlacementMode,
    pub allocator: AllocatorConfig,
}

impl PolicyConfig {
    /// `horizon` as a [`Horizon`] (its bound `nmpc.max_horizon` is checked by
    /// [`AgentConfig::validate`]).
    pub fn fixed_horizon(&self) -> Result<Horizon, ConfigError> {
        Horizon::try_from(self.horizon).map_err(|e| ConfigError::Invalid {
            field: "policy.horizon",
            reason: e.to_string(),
        })
    }
}

impl Default for PolicyConfig {
    fn default() -> Self {
        Self {
            kind: PolicyKind::Fixed,
            horizon: 30,
            placement: PlacementMode::Onboard,
            allocator: AllocatorConfig::default(),
        }
    }
}

/// Deterministic compute-time model: `t = c0 + c_stage·N + c_iter·N·iterations` for one
/// solve (× `cpu_factor` onboard), plus `transport_s` for a remote round trip.
///
/// Defaults fitted by hand to the release `atoc-nmpc` `timing` example on this machine (two
/// shared cores): warm closed-loop solves take ≈0.7 µs per stage and iteration (N = 30, 2
/// iterations: 44 µs; N = 100: 148 µs), cold chases ≈1–2 µs (N = 60, 19 iterations:
/// 1.2 ms); a rollout and setup cost ≈0.3 µs per stage. The transport is a loopback zenoh
/// `get` through a router (130–170 µs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModeledTiming {
    /// Fixed cost of a solve \[s\].
    pub c0_s: f64,
    /// Cost per stage (setup, rollout) \[s\].
    pub per_stage_s: f64,
    /// Cost per stage and iteration \[s\].
    pub per_stage_iteration_s: f64,
    /// Request/reply transport on top of the node's solve \[s\].
    pub transport_s: f64,
    /// Iterations assumed before any solve was seen (the delay estimate's prior).
    pub nominal_iterations: u32,
    /// Wall-clock limit on a remote request in this mode \[s\] (the modeled time is held to
    /// `remote_deadline_s`; the wall limit only catches a node that never answers, so runs
    /// stay reproducible while nodes answer within it).
    pub wall_timeout_s: f64,
}

impl Default for ModeledTiming {
    fn default() -> Self {
        Self {
            c0_s: 5e-6,
            per_stage_s: 0.3e-6,
            per_stage_iteration_s: 1.0e-6,
            transport_s: 150e-6,
            nominal_iterations: 5,
            wall_timeout_s: 1.0,
        }
    }
}

impl ModeledTiming {
    /// One solve's compute time on the reference machine \[s\].
    pub fn solve_s(&self, horizon: Horizon, iterations: u32) -> f64 {
        let n = f64::from(horizon.get());
        self.c0_s + self.per_stage_s * n + self.per_stage_iteration_s * n * f64::from(iterations)
    }
}

/// Everything one agent needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentConfig {
    /// This robot's id (the `<robot>` of its keys).
    pub robot: String,
    /// Camera whose estimates are used, or `"*"` for any.
    pub camera: String,
    /// Control period T_s \[s\] (Table 8.5: 0.04); must equal `nmpc.ts_s`.
    pub ts_s: f64,
    /// Lockstep: on tick k, wait (up to `camera_wait_s`) for the camera estimates stamped
    /// t_k. Realtime: use the latest estimates; when ticks queue up, serve only the newest.
    pub clock: ClockMode,
    pub policy: PolicyConfig,
    /// How long a remote solve may take, request to reply \[s\] (default 0.02: half a period,
    /// leaving room for an onboard fallback).
    pub remote_deadline_s: f64,
    /// Onboard solve time = measured × `cpu_factor` (default 1.0: this machine stands for the
    /// robot's processor; a small onboard CPU is slower by this factor).
    pub cpu_factor: f64,
    /// A named onboard processor (`pi4`, `slow-sbc`: [`CpuProfile`]); sets `cpu_factor`, which
    /// must then be left out (or equal), and the allocator's `c_ext` unless the file sets
    /// another than Table 8.4's (the same as `--cpu-profile`).
    pub cpu_profile: Option<CpuProfile>,
    pub timing: TimingMode,
    pub modeled: ModeledTiming,
    /// Time kept free before the period's deadline \[s\] (onboard time, i.e. after
    /// `cpu_factor`): an onboard solve's budget is `ts_s` minus the time already lost (a
    /// remote attempt) minus this (docs/deadlines.md). Default 2 ms, 5 % of T_s.
    pub deadline_margin_s: f64,
    /// Extra round-trip delay injected on remote requests (default none: [`LinkDelay`]).
    pub link_delay: LinkDelay,
    /// Lockstep: longest wall wait on a tick for the camera estimates stamped t_k \[s\].
    pub camera_wait_s: f64,
    /// Period of the live compute-node refresh (liveliness query) \[s\] (wall).
    pub node_refresh_s: f64,
    /// Weight of the newest sample in the running delay estimates, in (0, 1].
    pub delay_smoothing: f64,
    /// Oldest camera estimate the agent acts on \[s\] (default 0.5): until then it carries the
    /// pose forward by odometry and the target by its unicycle model; past it, it commands the
    /// wheels to rest and says so (a robot never drives on blind).
    pub camera_max_age_s: f64,
    /// Consecutive remote attempts not back by the deadline after which the agent stops
    /// asking (default 3); also when the running remote delay estimate exceeds the deadline.
    /// 0: always ask.
    pub remote_pause_after: u32,
    /// While remote requests are paused, one probe request every this much simulated time
    /// \[s\] (default 1): a success resumes them.
    pub remote_probe_s: f64,
    pub nmpc: NmpcConfig,
    /// Nominal robot model used for prediction, the observer and the NMPC (Table 3.2).
    pub ddr: DdrParams,
    pub observer: ObserverConfig,
    /// The camera's target shaped into the NMPC's reference (heading lag, slow target).
    pub reference: crate::estimate::ReferenceConfig,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            robot: "r1".into(),
            camera: "*".into(),
            ts_s: 0.04,
            clock: ClockMode::Lockstep,
            policy: PolicyConfig::default(),
            remote_deadline_s: 0.02,
            cpu_factor: 1.0,
            cpu_profile: None,
            timing: TimingMode::Measured,
            modeled: ModeledTiming::default(),
            deadline_margin_s: 0.002,
            link_delay: LinkDelay::default(),
            camera_wait_s: 0.5,
            node_refresh_s: 0.5,
            delay_smoothing: 0.2,
            camera_max_age_s: 0.5,
            remote_pause_after: 3,
            remote_probe_s: 1.0,
            nmpc: NmpcConfig::default(),
            ddr: DdrParams::thesis(),
            observer: ObserverConfig::default(),
            reference: crate::estimate::ReferenceConfig::default(),
        }
    }
}

impl AgentConfig {
    /// Parses and validates a TOML document.
    pub fn from_toml_str(s: &str) -> Result<Self, ConfigError> {
        let mut cfg: Self = atoc_bus::parse_toml(s).map_err(ConfigError::Toml)?;
        cfg.apply_cpu_profile()?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Runs on processor `p` whatever the file said (a command-line `--cpu-profile`): its
    /// `cpu_factor` and its offload penalty `c_ext`.
    pub fn set_cpu_profile(&mut self, p: CpuProfile) {
        self.write_cpu_profile(p, false);
    }

    /// Sets `cpu_factor` (and `c_ext`, see [`Self::cpu_profile`]) from `cpu_profile`; a
    /// `cpu_factor` other than its default 1 that disagrees with the profile is refused (the
    /// two name one processor).
    pub fn apply_cpu_profile(&mut self) -> Result<(), ConfigError> {
        if let Some(p) = self.cpu_profile {
            if self.cpu_factor != 1.0 && self.cpu_factor != p.cpu_factor() {
                return Err(self.profile_conflict(p));
            }
            // The file's own c_ext stays: it chose it for this processor.
            self.write_cpu_profile(p, true);
        }
        Ok(())
    }

    /// The one place a profile's two numbers are written. `c_ext` is the profile's unless
    /// `keep_chosen_c_ext` and it differs from Table 8.4's default: without the profile's
    /// value a `slow-sbc` robot would price every offload at 200 and never make one.
    fn write_cpu_profile(&mut self, p: CpuProfile, keep_chosen_c_ext: bool) {
        self.cpu_profile = Some(p);
        self.cpu_factor = p.cpu_factor();
        let w = &mut self.policy.allocator.weights;
        if !keep_chosen_c_ext || w.c_ext == SelectionWeights::default().c_ext {
            w.c_ext = p.c_ext();
        }
    }

    /// `cpu_factor` and `cpu_profile` name different processors.
    fn profile_conflict(&self, p: CpuProfile) -> ConfigError {
        ConfigError::Invalid {
            field: "cpu_factor",
            reason: format!(
                "{} but cpu_profile {} stands for {}: set one of them",
                self.cpu_factor,
                p.name(),
                p.cpu_factor()
            ),
        }
    }

    pub fn robot_id(&self) -> Result<Id, ConfigError> {
        Id::new(self.robot.as_str()).map_err(|e| ConfigError::Invalid {
            field: "robot",
            reason: e.to_string(),
        })
    }

    /// `None` for `"*"` (any camera).
    pub fn camera_id(&self) -> Result<Option<Id>, ConfigError> {
        if self.camera == "*" {
            return Ok(None);
        }
        Id::new(self.camera.as_str())
            .map(Some)
            .map_err(|e| ConfigError::Invalid {
                field: "camera",
                reason: e.to_string(),
            })
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        self.robot_id()?;
        self.camera_id()?;
        positive("ts_s", self.ts_s)?;
        if (self.ts_s - self.nmpc.ts_s).abs() > 1e-12 * self.ts_s {
            return Err(ConfigError::Invalid {
                field: "nmpc.ts_s",
                reason: format!(
                    "{} differs from ts_s = {} (the NMPC stage is one control period)",
                    self.nmpc.ts_s, self.ts_s
                ),
            });
        }
        positive("remote_deadline_s", self.remote_deadline_s)?;
        positive("cpu_factor", self.cpu_factor)?;
        non_negative("deadline_margin_s", self.deadline_margin_s)?;
        if self.deadline_margin_s >= self.ts_s {
            return Err(ConfigError::Invalid {
                field: "deadline_margin_s",
                reason: format!(
                    "{} leaves no time for a solve in a period of {} s",
                    self.deadline_margin_s, self.ts_s
                ),
            });
        }
        if let Some(p) = self.cpu_profile
            && self.cpu_factor != p.cpu_factor()
        {
            return Err(self.profile_conflict(p));
        }
        self.link_delay.validate()?;
        positive("camera_wait_s", self.camera_wait_s)?;
        positive("node_refresh_s", self.node_refresh_s)?;
        positive("camera_max_age_s", self.camera_max_age_s)?;
        positive("remote_probe_s", self.remote_probe_s)?;
        if !(self.delay_smoothing > 0.0 && self.delay_smoothing <= 1.0) {
            return Err(ConfigError::Invalid {
                field: "delay_smoothing",
                reason: format!("{} must be in (0, 1]", self.delay_smoothing),
            });
        }
        let m = &self.modeled;
        non_negative("modeled.c0_s", m.c0_s)?;
        non_negative("modeled.per_stage_s", m.per_stage_s)?;
        non_negative("modeled.per_stage_iteration_s", m.per_stage_iteration_s)?;
        non_negative("modeled.transport_s", m.transport_s)?;
        positive("modeled.wall_timeout_s", m.wall_timeout_s)?;
        let n = self.policy.horizon;
        if !Horizon::try_from(n).is_ok_and(|h| h.steps() <= self.nmpc.max_horizon) {
            return Err(ConfigError::Invalid {
                field: "policy.horizon",
                reason: format!("{n} is outside 1..={}", self.nmpc.max_horizon),
            });
        }
        if self.policy.kind == PolicyKind::Allocator {
            self.policy.allocator.validate_weights()?;
        }
        self.nmpc.validate().map_err(ConfigError::Nmpc)?;
        if !self.ddr.is_valid() {
            return Err(ConfigError::Invalid {
                field: "ddr",
                reason: "wheel or geometry parameters not finite or not positive".into(),
            });
        }
        self.observer.validate().map_err(ConfigError::Observer)?;
        self.reference.validate()?;
        Ok(())
    }
}
