//! What a run did, returned by [`crate::service::run`].

use std::collections::BTreeMap;

use atoc_protocol::ClockMode;

use crate::score::{ChaseScore, LandingScore};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldReport {
    pub world_id: String,
    /// The scenario's name.
    pub scenario: String,
    pub clock: ClockMode,
    /// Clock ticks published (k = 0, 1, …, so a full run of K periods has K + 1).
    pub steps: u64,
    /// Simulated time of the last tick \[s\].
    pub sim_time_s: f64,
    /// Wall time from tick 0 to the end \[s\].
    pub wall_time_s: f64,
    /// Wall time spent waiting for agents and compute nodes before tick 0 \[s\].
    pub startup_wall_s: f64,
    /// Periods whose command had not arrived when the next tick was due, per robot id.
    pub missed_deadlines: BTreeMap<String, u64>,
    pub missed_deadlines_total: u64,
    /// Commands refused: undecodable, invalid (NaN), unknown robot, robot id not matching
    /// its key, stamped after the latest tick, or older than the robot's latest command.
    pub rejected_commands: u64,
    /// Commands queued in the world at their effective time.
    pub commands_applied: u64,
    /// `truth/uav` samples published (one per truth period plus every tick not on it).
    pub truth_samples: u64,
    /// `ugv/<robot>/encoders` messages published, all robots.
    pub encoder_readings: u64,
    /// True when the run ended on the shutdown signal before the end of the scenario.
    pub interrupted: bool,
    /// When an agent was missing at start: agents seen live on other worlds, by world.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub agents_on_other_worlds: BTreeMap<String, Vec<String>>,
    /// The chase per robot, from every truth sample after the transient (`[score]`).
    #[serde(default)]
    pub scores: BTreeMap<String, ChaseScore>,
    /// Per robot, the chase at touchdown (the end of the descent, [`crate::score`]); a robot
    /// is missing when the run ended before it.
    #[serde(default)]
    pub landing: BTreeMap<String, LandingScore>,
    /// Times each robot's command watchdog stopped its wheels.
    #[serde(default)]
    pub watchdog_stops: BTreeMap<String, u64>,
    /// Every refused command by reason (`malformed`, `wrong_version`, `trailing_bytes`,
    /// `non_finite`, `out_of_range`, `wrong_type`, `unknown_robot`, `wrong_robot`,
    /// `far_future`, `stale`, `bad_key`, `queue_full`, …).
    #[serde(default)]
    pub refusals: BTreeMap<String, u64>,
    /// Commands the full command queue dropped (oldest first).
    #[serde(default)]
    pub queue_dropped: u64,
    /// Most commands waiting in the queue at once.
    #[serde(default)]
    pub queue_high_water: u64,
}

impl WorldReport {
    /// Position error RMS over every robot's samples (NaN with none).
    pub fn position_error_rms_m(&self) -> f64 {
        crate::score::pooled_rms(self.scores.values(), |s| {
            (s.position_error_rms_m, s.samples)
        })
    }

    /// Heading alignment RMS over every robot's samples (NaN with none).
    pub fn heading_error_rms_rad(&self) -> f64 {
        crate::score::pooled_rms(self.scores.values(), |s| {
            (s.heading_error_rms_rad, s.heading_samples)
        })
    }

    /// The largest landing offset of any robot \[m\] (NaN when none landed).
    pub fn landing_offset_max_m(&self) -> f64 {
        max_or_nan(self.landing.values().map(|l| l.offset_m))
    }

    /// The largest relative speed at touchdown of any robot \[m/s\] (NaN when none landed).
    pub fn landing_relative_speed_max_mps(&self) -> f64 {
        max_or_nan(self.landing.values().map(|l| l.relative_speed_mps))
    }

    /// The largest position error of any robot \[m\].
    pub fn position_error_max_m(&self) -> f64 {
        self.scores
            .values()
            .map(|s| s.position_error_max_m)
            .fold(0.0, f64::max)
    }
}

fn max_or_nan(values: impl Iterator<Item = f64>) -> f64 {
    values.fold(f64::NAN, f64::max)
}
