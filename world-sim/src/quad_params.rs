//! Quadrotor parameters (Table 3.3 / Table 8.1a), controller gains (Table 3.4 / Table 8.1b)
//! and the wrench map (3.2.7, 3.2.8).
//!
//! # Readings of the printed tables
//! - `c_τ = 0.06` is read as the drag-to-thrust ratio \[m\]: rotor `i` makes a drag torque
//!   `c_τ c_f Ω_i` about its axis. Taken as an absolute coefficient in 3.2.4 it would give
//!   ~4·10⁴ N·m at hover.
//! - The yaw row of M in 3.2.8 is printed `−|c_τi|` for every rotor, which would make the
//!   yaw torque proportional to the thrust and yaw uncontrollable. 3.2.4 says the sign follows
//!   the spin direction, so rotors 1, 3 (on ±x) spin CW (`+c_τ`) and 2, 4 (on ±y) CCW (`−c_τ`).
//!   Rotor positions follow the printed roll/pitch rows: 1 at +x, 2 at +y, 3 at −x, 4 at −y.
//! - Table 3.4 lists `K_da = diag(150, 150, 50)`, `K_pa = diag(15, 15, 10)`. Read literally,
//!   roll obeys `J s² + 150 s + 15`, whose slow pole is at −0.1 rad/s: an attitude error takes
//!   ~40 s to settle and a position step is not followed. We read the values in the P-before-D
//!   order of the position columns: `K_pa = diag(150, 150, 50)`, `K_da = diag(15, 15, 10)`
//!   (roll/pitch poles −10.2 and −507 rad/s, the first nearly cancelled by the zero of the
//!   rate feed-forward at −10; yaw poles −5.2 and −176). Both are configurable.
//!
//! # Rotor limits
//! Rotor speeds are limited to `[0, ω_max]` (Ω = ω|ω| ≥ 0: no reverse thrust). Hover needs
//! `ω_h = √(m g / (4 c_f)) ≈ 794 rad/s`; the default `ω_max = 1250 rad/s` (≈ 11 900 rpm) gives
//! a thrust-to-weight ratio `(ω_max/ω_h)² ≈ 2.48`.

use nalgebra::{Matrix4, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::error::WorldError;

fn default_gravity() -> f64 {
    9.81
}

/// Physical parameters of the quadrotor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadParams {
    /// m \[kg\] (Table 3.3).
    pub mass_kg: f64,
    /// diag(J_x, J_y, J_z) \[kg·m²\] (Table 3.3).
    pub inertia_kg_m2: [f64; 3],
    /// Arm length l \[m\] (Table 3.3).
    pub arm_length_m: f64,
    /// Thrust coefficient c_f \[N/(rad/s)²\] (Table 3.3).
    pub thrust_coeff: f64,
    /// Drag torque per unit thrust c_τ \[m\] (Table 3.3, see the module docs).
    pub drag_torque_ratio_m: f64,
    /// g \[m/s²\].
    #[serde(default = "default_gravity")]
    pub gravity_mps2: f64,
    /// Largest rotor speed \[rad/s\] (our choice, see the module docs).
    pub rotor_speed_max_radps: f64,
}

impl Default for QuadParams {
    fn default() -> Self {
        Self::thesis()
    }
}

impl QuadParams {
    /// Table 3.3 with ω_max = 1250 rad/s.
    pub const fn thesis() -> Self {
        Self {
            mass_kg: 1.5,
            inertia_kg_m2: [0.029125, 0.029125, 0.055225],
            arm_length_m: 0.2555,
            thrust_coeff: 5.84e-6,
            drag_torque_ratio_m: 0.06,
            gravity_mps2: 9.81,
            rotor_speed_max_radps: 1250.0,
        }
    }

    /// `ω_h = √(m g / (4 c_f))`.
    pub fn hover_rotor_speed_radps(&self) -> f64 {
        (self.mass_kg * self.gravity_mps2 / (4.0 * self.thrust_coeff)).sqrt()
    }

    /// `4 c_f ω_max² / (m g)`.
    pub fn thrust_to_weight(&self) -> f64 {
        4.0 * self.thrust_coeff * self.rotor_speed_max_radps.powi(2)
            / (self.mass_kg * self.gravity_mps2)
    }

    pub(crate) fn validate(&self) -> Result<(), WorldError> {
        let pos = [
            ("mass_kg", self.mass_kg),
            ("inertia_kg_m2[0]", self.inertia_kg_m2[0]),
            ("inertia_kg_m2[1]", self.inertia_kg_m2[1]),
            ("inertia_kg_m2[2]", self.inertia_kg_m2[2]),
            ("arm_length_m", self.arm_length_m),
            ("thrust_coeff", self.thrust_coeff),
            ("drag_torque_ratio_m", self.drag_torque_ratio_m),
            ("gravity_mps2", self.gravity_mps2),
            ("rotor_speed_max_radps", self.rotor_speed_max_radps),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(WorldError::InvalidConfig(format!(
                    "quadrotor {name} must be positive and finite, got {v}"
                )));
            }
        }
        if self.thrust_to_weight() <= 1.0 {
            return Err(WorldError::InvalidConfig(format!(
                "quadrotor thrust-to-weight ratio {:.3} ≤ 1: it cannot hover",
                self.thrust_to_weight()
            )));
        }
        Ok(())
    }
}

fn default_max_tilt() -> f64 {
    0.5
}

/// Gains of the position and yaw controller (A.2.11, A.2.13), diagonals in x, y, z order
/// (roll, pitch, yaw for the attitude ones).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionYawGains {
    /// K_pp \[1/s²\] (Table 3.4).
    pub kpp: [f64; 3],
    /// K_ip \[1/s³\] (Table 3.4).
    pub kip: [f64; 3],
    /// K_dp \[1/s\] (Table 3.4).
    pub kdp: [f64; 3],
    /// K_pa \[N·m/rad\] (Table 3.4, read as in the module docs).
    pub kpa: [f64; 3],
    /// K_da \[N·m/(rad/s)\] (Table 3.4, read as in the module docs).
    pub kda: [f64; 3],
    /// Limit on the commanded roll and pitch \[rad\]. Not in the thesis (the small-angle
    /// inversion A.2.10 only holds for small angles); it keeps a large initial error from
    /// flipping the vehicle. Smooth scenarios stay far below it.
    #[serde(default = "default_max_tilt")]
    pub max_tilt_rad: f64,
}

impl Default for PositionYawGains {
    fn default() -> Self {
        Self::thesis()
    }
}

impl PositionYawGains {
    /// Table 3.4 (attitude columns read as in the module docs).
    pub const fn thesis() -> Self {
        Self {
            kpp: [50.0, 50.0, 50.0],
            kip: [0.1, 0.1, 0.5],
            kdp: [15.0, 15.0, 10.0],
            kpa: [150.0, 150.0, 50.0],
            kda: [15.0, 15.0, 10.0],
            max_tilt_rad: 0.5,
        }
    }

    /// Table 3.4 with the attitude columns taken in their printed order
    /// (`K_da = diag(150, 150, 50)`, `K_pa = diag(15, 15, 10)`).
    pub const fn thesis_literal() -> Self {
        Self {
            kpa: [15.0, 15.0, 10.0],
            kda: [150.0, 150.0, 50.0],
            ..Self::thesis()
        }
    }

    pub(crate) fn validate(&self) -> Result<(), WorldError> {
        let all = [self.kpp, self.kip, self.kdp, self.kpa, self.kda];
        if all.iter().flatten().any(|g| !(g.is_finite() && *g >= 0.0)) {
            return Err(WorldError::InvalidConfig(
                "controller gains must be finite and non-negative".into(),
            ));
        }
        if self
            .kpp
            .iter()
            .chain(&self.kdp)
            .chain(&self.kpa)
            .chain(&self.kda)
            .any(|g| *g <= 0.0)
        {
            return Err(WorldError::InvalidConfig(
                "proportional and derivative gains must be positive".into(),
            ));
        }
        if !(self.max_tilt_rad.is_finite() && self.max_tilt_rad > 0.0 && self.max_tilt_rad < 1.5) {
            return Err(WorldError::InvalidConfig(format!(
                "max_tilt_rad must be in (0, 1.5), got {}",
                self.max_tilt_rad
            )));
        }
        Ok(())
    }
}

/// Quadrotor section of the world config.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadrotorConfig {
    #[serde(default)]
    pub params: QuadParams,
    #[serde(default)]
    pub gains: PositionYawGains,
}

/// The wrench map 3.2.7 as one 4×4 matrix `[T, τ_x, τ_y, τ_z]ᵀ = A Ω`, and its inverse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchMap {
    pub a: Matrix4<f64>,
    pub a_inv: Matrix4<f64>,
}

impl WrenchMap {
    /// Rows: `c_f Σ Ω_i`; `l c_f (Ω₂ − Ω₄)`; `l c_f (Ω₃ − Ω₁)`; `c_τ c_f (Ω₁ − Ω₂ + Ω₃ − Ω₄)`.
    pub fn new(p: &QuadParams) -> Result<Self, WorldError> {
        let c = p.thrust_coeff;
        let l = p.arm_length_m * c;
        let k = p.drag_torque_ratio_m * c;
        let a = Matrix4::new(c, c, c, c, 0.0, l, 0.0, -l, -l, 0.0, l, 0.0, k, -k, k, -k);
        let a_inv = a
            .try_inverse()
            .ok_or_else(|| WorldError::InvalidConfig("wrench map is singular".into()))?;
        Ok(Self { a, a_inv })
    }

    /// `Ω` for a wrench, before saturation.
    pub fn rotor_inputs(&self, thrust_n: f64, torque_nm: &Vector3<f64>) -> Vector4<f64> {
        self.a_inv * Vector4::new(thrust_n, torque_nm[0], torque_nm[1], torque_nm[2])
    }

    /// `(T, τ)` produced by `Ω`.
    pub fn wrench(&self, omega_sq: &Vector4<f64>) -> (f64, Vector3<f64>) {
        let w = self.a * omega_sq;
        (w[0], Vector3::new(w[1], w[2], w[3]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrench_map_matches_3_2_8_and_inverts() {
        let p = QuadParams::thesis();
        let m = WrenchMap::new(&p).unwrap();
        assert!((m.a * m.a_inv - Matrix4::identity()).norm() < 1e-9);
        // Rotor 2 alone (at +y, CCW): thrust c_f, roll +l c_f, no pitch, yaw −c_τ c_f.
        let (t, tau) = m.wrench(&Vector4::new(0.0, 1.0, 0.0, 0.0));
        let c = p.thrust_coeff;
        assert!((t - c).abs() < 1e-18);
        assert!(
            (tau - Vector3::new(p.arm_length_m * c, 0.0, -p.drag_torque_ratio_m * c)).norm()
                < 1e-18
        );
        // Rotor 1 alone (at +x): p₁ × e_z = (0, −l, 0) (3.2.3).
        let (_, tau1) = m.wrench(&Vector4::new(1.0, 0.0, 0.0, 0.0));
        let arm = Vector3::new(p.arm_length_m, 0.0, 0.0).cross(&Vector3::z()) * c;
        assert!((tau1.xy() - arm.xy()).norm() < 1e-18);
    }

    #[test]
    fn thrust_to_weight_in_the_documented_band() {
        let p = QuadParams::thesis();
        let tw = p.thrust_to_weight();
        assert!((2.0..3.0).contains(&tw), "T/W = {tw}");
        assert!(
            (tw - (p.rotor_speed_max_radps / p.hover_rotor_speed_radps()).powi(2)).abs() < 1e-12
        );
        assert!(p.validate().is_ok());
        let weak = QuadParams {
            rotor_speed_max_radps: 700.0,
            ..p
        };
        assert!(weak.validate().is_err());
        let nan = QuadParams {
            mass_kg: f64::NAN,
            ..p
        };
        assert!(nan.validate().is_err());
    }
}
