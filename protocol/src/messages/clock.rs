//! Lockstep clock ticks from world-sim.

use serde::{Deserialize, Serialize};

use crate::message::MessageKind;
use crate::validate::{Checker, ValidationError};

/// One simulated time step has begun.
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
