//! [`FixedPolicy`]: the same N and placement every period.

use atoc_protocol::Horizon;

use super::choice::{Choice, Policy, PolicyContext};
use crate::config::{PlacementMode, PolicyConfig};
use crate::error::ConfigError;

/// A constant N and placement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPolicy {
    pub horizon: Horizon,
    pub placement: PlacementMode,
}

impl TryFrom<&PolicyConfig> for FixedPolicy {
    type Error = ConfigError;
    fn try_from(c: &PolicyConfig) -> Result<Self, ConfigError> {
        Ok(Self {
            horizon: c.fixed_horizon()?,
            placement: c.placement,
        })
    }
}

impl Policy for FixedPolicy {
    fn decide(&mut self, _ctx: &PolicyContext<'_>) -> Choice {
        Choice {
            horizon: self.horizon,
            placement: self.placement,
            predicted_time_s: None,
            predictions: Vec::new(),
            probe: false,
        }
    }

    fn horizons(&self) -> &[Horizon] {
        std::slice::from_ref(&self.horizon)
    }
}
