//! The robot's own I/O: encoder readings in, wheel speed set-points out.

use serde::{Deserialize, Serialize};

use crate::id::Id;
use crate::kind::MessageKind;
use crate::validate::{Checker, ValidationError};

/// Wheel angles as the encoders give them (cumulative, not wrapped; quantized by the sim).
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderReading {
    /// Simulated time of the reading (ns).
    pub stamp_ns: u64,
    pub robot: Id,
    /// Right wheel angle (rad).
    pub angle_r_rad: f64,
    /// Left wheel angle (rad).
    pub angle_l_rad: f64,
}

impl EncoderReading {
    pub fn validate(&self) -> Result<(), ValidationError> {
        let c = Checker(MessageKind::EncoderReading);
        c.finite("angle_r_rad", self.angle_r_rad)?;
        c.finite("angle_l_rad", self.angle_l_rad)
    }
}

/// Desired wheel speeds for the PI loops. The sim applies them at `stamp_ns + delay_ns`, so
/// the time spent computing and transporting them is physical.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelCmd {
    pub robot: Id,
    /// Increases by one per command from this robot.
    pub seq: u64,
    /// Simulated time of the state the command was computed from (ns).
    pub stamp_ns: u64,
    /// Right wheel set-point `ω_dr` (rad/s).
    pub omega_dr_radps: f64,
    /// Left wheel set-point `ω_dl` (rad/s).
    pub omega_dl_radps: f64,
    /// Compute plus transport time the command carries (ns).
    pub delay_ns: u64,
}

impl WheelCmd {
    pub fn validate(&self) -> Result<(), ValidationError> {
        let c = Checker(MessageKind::WheelCmd);
        c.finite("omega_dr_radps", self.omega_dr_radps)?;
        c.finite("omega_dl_radps", self.omega_dl_radps)
    }

    /// Simulated time at which the sim applies the command (ns) (saturating).
    pub fn apply_at_ns(&self) -> u64 {
        self.stamp_ns.saturating_add(self.delay_ns)
    }
}
