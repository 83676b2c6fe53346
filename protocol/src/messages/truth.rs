//! Ground truth from world-sim, for scoring and plots (never for control).

use serde::{Deserialize, Serialize};

use crate::id::Id;
use crate::kind::MessageKind;
use crate::validate::{Checker, ValidationError};

/// Length of the DDR state `[x, y, θ, i_r, ω_r, e_r, i_l, ω_l, e_l]` (5.1.2).
pub const UGV_STATE_LEN: usize = 9;

/// True quadrotor state (3.2.9): position, attitude, velocity, body rates.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthUav {
    /// Simulated time (ns).
    pub stamp_ns: u64,
    /// Position `p` in the world frame (m).
    pub position_m: [f64; 3],
    /// Attitude `Φ = (roll, pitch, yaw)`, Z-Y-X Euler angles of `R` (rad).
    pub attitude_rad: [f64; 3],
    /// Linear velocity `v` in the world frame (m/s).
    pub velocity_mps: [f64; 3],
    /// Angular velocity `ω` in the body frame (`Ṙ = R[ω]×`) (rad/s).
    pub body_rate_radps: [f64; 3],
}

impl TruthUav {
    pub fn validate(&self) -> Result<(), ValidationError> {
        let c = Checker(MessageKind::TruthUav);
        c.finite_all("position_m", &self.position_m)?;
        c.finite_all("attitude_rad", &self.attitude_rad)?;
        c.finite_all("velocity_mps", &self.velocity_mps)?;
        c.finite_all("body_rate_radps", &self.body_rate_radps)
    }
}

/// True DDR state of one robot (5.1.2).
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthUgv {
    /// Simulated time (ns).
    pub stamp_ns: u64,
    pub robot: Id,
    /// `[x m, y m, θ rad, i_r A, ω_r rad/s, e_r rad, i_l A, ω_l rad/s, e_l rad]`, the order of
    /// `atoc_control::ddr` (e = integral of the wheel speed error in the PI loop).
    pub state: [f64; UGV_STATE_LEN],
}

impl TruthUgv {
    pub fn validate(&self) -> Result<(), ValidationError> {
        Checker(MessageKind::TruthUgv).finite_all("state", &self.state)
    }
}
