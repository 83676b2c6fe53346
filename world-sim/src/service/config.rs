//! The service configuration (TOML): the world itself under `[world]`, plus how time runs.
//!
//! ```toml
//! clock = "lockstep"           # or "realtime"
//! truth_rate_hz = 100          # truth between ticks; its period must divide into fine steps
//! control_period_s = 0.04      # Ts (Table 3.1); a multiple of world.fine_step_ns
//! lockstep_timeout_s = 2.0     # wall wait for each period's commands, then hold + count
//! startup_wait_s = 10.0        # wall wait for agents and a compute node before tick 0
//! # duration_s = 30.0          # default: the scenario's duration
//! realtime_factor = 1.0        # realtime: simulated seconds per wall second
//! command_timeout_s = 0.2      # the robots' motor-controller watchdog (0: off)
//! progress_every_s = 10.0      # an info log of the chase's score so far (0: none)
//! auto_robots = false          # true: one robot per agent live at start (--robots auto)
//!
//! [score]                      # crate::score::ScoreConfig
//! transient_s = 5.0
//! heading_min_speed_mps = 0.1
//!
//! [world]                      # crate::config::WorldConfig (world_id, seed, scenario, ...)
//! world_id = "default"
//! scenario = "thesis"          # built-in name or TOML file path
//! ```
//! `[world]` is a table rather than flattened fields because serde cannot combine
//! `flatten` with `deny_unknown_fields`.

use std::time::Duration;

use atoc_control::check::{non_negative, positive};
use atoc_control::time::s_to_ns;
use atoc_protocol::ClockMode;
use serde::{Deserialize, Serialize};

use super::error::ServiceError;
use crate::config::WorldConfig;
use crate::scenario::Scenario;
use crate::score::ScoreConfig;

fn default_truth_rate() -> u32 {
    100
}
/// Ts = 0.04 s (Table 3.1).
fn default_period() -> f64 {
    0.04
}
fn default_lockstep_timeout() -> f64 {
    2.0
}
fn default_startup_wait() -> f64 {
    10.0
}
fn one() -> f64 {
    1.0
}
fn default_command_timeout() -> f64 {
    0.2
}
fn default_progress() -> f64 {
    10.0
}

/// Longest run accepted \[s\] (a year: far from the u64 nanosecond limit of 584 years).
pub const MAX_DURATION_S: f64 = 365.0 * 86_400.0;

/// The `world-sim` service's configuration (example: `deploy/config/world-sim.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSimConfig {
    #[serde(default)]
    pub world: WorldConfig,
    #[serde(default)]
    pub clock: ClockMode,
    /// Truth publication rate \[Hz\] (default 100, so a 30 Hz camera finds a sample near
    /// each frame); must divide 1e9 and its period be a multiple of the fine step.
    #[serde(default = "default_truth_rate")]
    pub truth_rate_hz: u32,
    /// Control period Ts \[s\] (default 0.04, Table 3.1).
    #[serde(default = "default_period")]
    pub control_period_s: f64,
    /// Lockstep: wall time to wait for each period's commands \[s\] (default 2).
    #[serde(default = "default_lockstep_timeout")]
    pub lockstep_timeout_s: f64,
    /// Wall time to wait for every robot's agent and one compute node before tick 0 \[s\]
    /// (default 10; 0 starts at once).
    #[serde(default = "default_startup_wait")]
    pub startup_wait_s: f64,
    /// Simulated duration \[s\]; default the scenario's (end of the descent).
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// Realtime: simulated seconds per wall second (default 1).
    #[serde(default = "one")]
    pub realtime_factor: f64,
    /// The watchdog of each robot's motor controller \[s\] (default 0.2 = 5 periods): once a
    /// robot has had a command, if no newer one is stamped within this simulated time its
    /// wheel set-points go to zero until the next (a robot never drives on a stale command).
    /// 0 turns it off.
    #[serde(default = "default_command_timeout")]
    pub command_timeout_s: f64,
    /// Simulated seconds between progress logs (info: the score so far); 0: none.
    #[serde(default = "default_progress")]
    pub progress_every_s: f64,
    /// Simulate one robot per agent live on the world at start (ids sorted, each with the
    /// default robot of `[[world.robot]]`), instead of the configured robots.
    #[serde(default)]
    pub auto_robots: bool,
    #[serde(default)]
    pub score: ScoreConfig,
}

impl Default for WorldSimConfig {
    fn default() -> Self {
        Self {
            world: WorldConfig::default(),
            clock: ClockMode::default(),
            truth_rate_hz: default_truth_rate(),
            control_period_s: default_period(),
            lockstep_timeout_s: default_lockstep_timeout(),
            startup_wait_s: default_startup_wait(),
            duration_s: None,
            realtime_factor: 1.0,
            command_timeout_s: default_command_timeout(),
            progress_every_s: default_progress(),
            auto_robots: false,
            score: ScoreConfig::default(),
        }
    }
}

/// The config's times on the world's nanosecond grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    pub period_ns: u64,
    pub truth_period_ns: u64,
    pub lockstep_timeout: Duration,
    pub startup_wait: Duration,
}

impl WorldSimConfig {
    pub fn from_toml_str(text: &str) -> Result<Self, ServiceError> {
        atoc_bus::parse_toml(text).map_err(ServiceError::ConfigParse)
    }

    /// Checks everything but the scenario and returns the times in nanoseconds.
    pub fn timing(&self) -> Result<Timing, ServiceError> {
        self.world.validate()?;
        let fine = self.world.fine_step_ns;
        let ts = positive("control_period_s", self.control_period_s)?;
        if ts > 10.0 {
            return Err(ServiceError::invalid(format!(
                "control_period_s must be at most 10 s, got {ts}"
            )));
        }
        let period_ns = s_to_ns(ts);
        if period_ns == 0 || !period_ns.is_multiple_of(fine) {
            return Err(ServiceError::invalid(format!(
                "control_period_s {ts} s = {period_ns} ns is not a multiple of fine_step_ns {fine}"
            )));
        }
        let rate = self.truth_rate_hz;
        if rate == 0 || !1_000_000_000u64.is_multiple_of(u64::from(rate)) {
            return Err(ServiceError::invalid(format!(
                "truth_rate_hz must divide 1e9, got {rate}"
            )));
        }
        let truth_period_ns = 1_000_000_000 / u64::from(rate);
        if !truth_period_ns.is_multiple_of(fine) {
            return Err(ServiceError::invalid(format!(
                "truth period {truth_period_ns} ns is not a multiple of fine_step_ns {fine}"
            )));
        }
        let timeout = positive("lockstep_timeout_s", self.lockstep_timeout_s)?;
        let wait = non_negative("startup_wait_s", self.startup_wait_s)?;
        positive("realtime_factor", self.realtime_factor)?;
        non_negative("command_timeout_s", self.command_timeout_s)?;
        non_negative("progress_every_s", self.progress_every_s)?;
        non_negative("score.transient_s", self.score.transient_s)?;
        non_negative(
            "score.heading_min_speed_mps",
            self.score.heading_min_speed_mps,
        )?;
        if let Some(d) = self.duration_s {
            positive("duration_s", d)?;
        }
        for (what, v) in [
            ("lockstep_timeout_s", timeout),
            ("startup_wait_s", wait),
            ("duration_s", self.duration_s.unwrap_or(0.0)),
        ] {
            if v > MAX_DURATION_S {
                return Err(ServiceError::invalid(format!(
                    "{what} must be at most {MAX_DURATION_S} s, got {v}"
                )));
            }
        }
        Ok(Timing {
            period_ns,
            truth_period_ns,
            lockstep_timeout: Duration::from_secs_f64(timeout),
            startup_wait: Duration::from_secs_f64(wait),
        })
    }

    /// Simulated duration \[ns\]: `duration_s`, else the scenario's.
    pub fn duration_ns(&self, scenario: &Scenario) -> Result<u64, ServiceError> {
        let d = self.duration_s.unwrap_or_else(|| scenario.duration_s());
        if !(d.is_finite() && d > 0.0 && d <= MAX_DURATION_S) {
            return Err(ServiceError::invalid(format!(
                "the run must last a positive finite time of at most {MAX_DURATION_S} s, got {d}"
            )));
        }
        Ok(s_to_ns(d))
    }
}
