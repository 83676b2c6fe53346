//! Lockstep clock ticks from world-sim.

use serde::{Deserialize, Serialize};

use crate::kind::MessageKind;
use crate::validate::{Checker, ValidationError};

/// Who drives simulated time: one setting that world-sim and the agents must agree on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// As fast as the machine allows: world-sim waits for every robot's command each period,
    /// an agent for the camera estimates of the current tick.
    #[default]
    Lockstep,
    /// Paced by the wall clock: nobody waits for anybody; the newest data is used.
    Realtime,
}

impl ClockMode {
    pub const fn as_str(self) -> &'static str {
        match self {
            ClockMode::Lockstep => "lockstep",
            ClockMode::Realtime => "realtime",
        }
    }
}

impl std::fmt::Display for ClockMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for ClockMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "lockstep" => Ok(ClockMode::Lockstep),
            "realtime" => Ok(ClockMode::Realtime),
            _ => Err(format!("clock {s:?}: expected lockstep or realtime")),
        }
    }
}

/// One simulated time step has begun.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClockTick {
    /// Simulated time (ns).
    pub stamp_ns: u64,
    /// Step index, 0 at the start of the run.
    pub step: u64,
    /// Step length (ns); never 0.
    pub period_ns: u64,
}

impl ClockTick {
    pub fn validate(&self) -> Result<(), ValidationError> {
        if self.period_ns == 0 {
            return Err(Checker(MessageKind::ClockTick).range("period_ns", "must be > 0".into()));
        }
        Ok(())
    }
}
