//! The target as the camera gives it (5.1.4) and its prediction over the horizon: RK4 of
//! the unicycle (3.1.1) at the measured, constant `(ṽ_t, ω̃_t)` (6.3.6).

use atoc_control::{rk4, unicycle};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::NmpcError;

/// `[x_t, y_t, θ_t, v_t, ω_t]` of 5.1.4.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetState {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    pub v_mps: f64,
    pub omega_radps: f64,
}

impl TargetState {
    pub fn from_array(a: [f64; 5]) -> Self {
        Self {
            x_m: a[0],
            y_m: a[1],
            theta_rad: a[2],
            v_mps: a[3],
            omega_radps: a[4],
        }
    }

    pub fn to_array(&self) -> [f64; 5] {
        [
            self.x_m,
            self.y_m,
            self.theta_rad,
            self.v_mps,
            self.omega_radps,
        ]
    }

    pub(crate) fn check(&self) -> Result<(), NmpcError> {
        if self.to_array().iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(NmpcError::NonFinite {
                what: "target state",
            })
        }
    }
}

/// Fills `poses[k]` with the predicted target pose `ξ_t(k)`, `k = 0..poses.len()`, one RK4
/// step of `T_s` per stage (the unicycle has no stiff mode, so no substeps are needed).
pub fn predict_target(target: &TargetState, ts_s: f64, poses: &mut [Vector3<f64>]) {
    let mut p = Vector3::new(target.x_m, target.y_m, target.theta_rad);
    let (v, w) = (target.v_mps, target.omega_radps);
    for slot in poses.iter_mut() {
        *slot = p;
        p = rk4::step(|s| unicycle::derivative(s, v, w), &p, ts_s);
    }
}
