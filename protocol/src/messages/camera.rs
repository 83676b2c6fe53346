//! Camera estimates from the compute node (3.2.10-3.2.13).

use serde::{Deserialize, Serialize};

use super::nmpc::TARGET_LEN;
use crate::id::Id;
use crate::kind::MessageKind;
use crate::validate::{Checker, ValidationError};

/// Estimated agent pose and world-frame velocity (pose measurement + EKF).
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraUgv {
    /// Simulated time of the image (ns).
    pub stamp_ns: u64,
    pub cam: Id,
    pub robot: Id,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    pub vx_mps: f64,
    pub vy_mps: f64,
}

impl CameraUgv {
    pub fn validate(&self) -> Result<(), ValidationError> {
        let c = Checker(MessageKind::CameraUgv);
        c.finite("x_m", self.x_m)?;
        c.finite("y_m", self.y_m)?;
        c.finite("theta_rad", self.theta_rad)?;
        c.finite("vx_mps", self.vx_mps)?;
        c.finite("vy_mps", self.vy_mps)
    }
}

/// The quadrotor projected on the ground as a unicycle (3.2.10-3.2.13), plus its altitude.
/// `valid == false` means the estimate is held from the last good image (values still finite).
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraUav {
    /// Simulated time of the image (ns).
    pub stamp_ns: u64,
    pub cam: Id,
    pub x_m: f64,
    pub y_m: f64,
    /// Heading of the ground velocity, atan2(v_y, v_x) (rad).
    pub theta_rad: f64,
    /// Ground speed (m/s).
    pub v_mps: f64,
    /// Heading rate (rad/s).
    pub omega_radps: f64,
    /// Altitude (m) (for landing).
    pub z_m: f64,
    pub valid: bool,
}

impl CameraUav {
    pub fn validate(&self) -> Result<(), ValidationError> {
        let c = Checker(MessageKind::CameraUav);
        c.finite("x_m", self.x_m)?;
        c.finite("y_m", self.y_m)?;
        c.finite("theta_rad", self.theta_rad)?;
        c.finite("v_mps", self.v_mps)?;
        c.finite("omega_radps", self.omega_radps)?;
        c.finite("z_m", self.z_m)
    }

    /// The NMPC target `[x, y, θ, v, ω]` in the order of [`crate::SolveRequest::target`].
    pub fn target(&self) -> [f64; TARGET_LEN] {
        [
            self.x_m,
            self.y_m,
            self.theta_rad,
            self.v_mps,
            self.omega_radps,
        ]
    }
}
