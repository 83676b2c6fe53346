//! Physical parameters of the differential-drive robot (thesis Table 3.2), in SI units.
//!
//! Table 3.2 prints L in mH, b in µN·m/(rad/s) and J in g·m²; the defaults below are those
//! values converted to H, N·m/(rad/s) and kg·m².

use serde::{Deserialize, Serialize};

/// One wheel: DC motor (3.1.8) plus its PI speed loop (3.1.9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelParams {
    /// Armature resistance R \[Ω\].
    pub resistance_ohm: f64,
    /// Armature inductance L \[H\].
    pub inductance_h: f64,
    /// Motor constant KΦ [N·m/A].
    pub motor_constant: f64,
    /// Viscous friction b [N·m/(rad/s)].
    pub friction: f64,
    /// Wheel-side inertia J [kg·m²].
    pub inertia_kg_m2: f64,
    /// PI proportional gain K_p [V/(rad/s)].
    pub kp: f64,
    /// PI integral gain K_i [V/rad].
    pub ki: f64,
}

impl WheelParams {
    /// Right wheel of Table 3.2.
    pub const fn thesis_right() -> Self {
        Self {
            resistance_ohm: 2.0,
            inductance_h: 30e-3,
            motor_constant: 0.5,
            friction: 0.1e-6,
            inertia_kg_m2: 10e-3,
            kp: 0.1,
            ki: 2.0,
        }
    }

    /// Left wheel of Table 3.2.
    pub const fn thesis_left() -> Self {
        Self {
            resistance_ohm: 1.8,
            inductance_h: 20e-3,
            motor_constant: 0.6,
            friction: 0.2e-6,
            inertia_kg_m2: 8e-3,
            kp: 0.2,
            ki: 1.0,
        }
    }

    /// True when every parameter is finite and the physical ones are positive.
    pub fn is_valid(&self) -> bool {
        let all = [
            self.resistance_ohm,
            self.inductance_h,
            self.motor_constant,
            self.friction,
            self.inertia_kg_m2,
            self.kp,
            self.ki,
        ];
        all.iter().all(|v| v.is_finite())
            && self.resistance_ohm > 0.0
            && self.inductance_h > 0.0
            && self.motor_constant > 0.0
            && self.friction >= 0.0
            && self.inertia_kg_m2 > 0.0
    }
}

/// The whole robot: two wheels, their radius and the axle length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DdrParams {
    pub right: WheelParams,
    pub left: WheelParams,
    /// Wheel radius r \[m\] (Table 3.2).
    pub wheel_radius_m: f64,
    /// Distance between the wheels d \[m\] (Table 3.2).
    pub axle_length_m: f64,
}

impl Default for DdrParams {
    fn default() -> Self {
        Self::thesis()
    }
}

impl DdrParams {
    /// Table 3.2.
    pub const fn thesis() -> Self {
        Self {
            right: WheelParams::thesis_right(),
            left: WheelParams::thesis_left(),
            wheel_radius_m: 0.034,
            axle_length_m: 0.165,
        }
    }

    pub fn is_valid(&self) -> bool {
        self.right.is_valid()
            && self.left.is_valid()
            && self.wheel_radius_m.is_finite()
            && self.wheel_radius_m > 0.0
            && self.axle_length_m.is_finite()
            && self.axle_length_m > 0.0
    }
}
