//! The world configuration (TOML).
//!
//! ```toml
//! world_id = "default"       # key prefix atoc/<world_id>/ (used by the service)
//! seed = 0                   # encoder noise streams
//! fine_step_ns = 1000000     # integration step (1 kHz)
//! scenario = "thesis"        # built-in name or file, resolved by the caller
//!
//! [encoder]
//! rate_hz = 100              # sample rate; its period must be a multiple of fine_step_ns
//! counts_per_rev = 4096
//! noise_std_counts = 0.0     # Gaussian noise added before quantization, in counts
//!
//! [quadrotor.params]         # Table 3.3 (see quad_params), all optional
//! [quadrotor.gains]          # Table 3.4, all optional
//!
//! [[robot]]                  # default: one robot "ugv0" with Table 3.2 and Table 8.5
//! id = "ugv0"
//! [robot.initial]            # Table 8.5: all zero; any of x_m, y_m, theta_rad, i_r_a,
//! x_m = 0.0                  # omega_r_radps, e_r_rad, i_l_a, omega_l_radps, e_l_rad
//! [robot.scale]              # truth = nominal × factors (all default 1): resistance,
//! wheel_radius = 1.02        # inductance, motor_constant, friction, inertia (both
//!                            # wheels), wheel_radius, axle_length
//! # [robot.params] ...       # or a full DdrParams replacing the nominal (then scaled)
//! ```

use atoc_control::{DdrParams, DdrState};
use serde::{Deserialize, Serialize};

use crate::error::WorldError;
use crate::quad_params::QuadrotorConfig;

fn default_world_id() -> String {
    atoc_protocol::DEFAULT_WORLD.into()
}
fn default_fine_step() -> u64 {
    1_000_000
}
fn default_scenario() -> String {
    "thesis".into()
}
fn default_robots() -> Vec<RobotConfig> {
    vec![RobotConfig::default()]
}
fn default_rate() -> u32 {
    100
}
fn default_cpr() -> u32 {
    4096
}
fn one() -> f64 {
    1.0
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    #[serde(default = "default_world_id")]
    pub world_id: String,
    #[serde(default)]
    pub seed: u64,
    #[serde(default = "default_fine_step")]
    pub fine_step_ns: u64,
    #[serde(default = "default_scenario")]
    pub scenario: String,
    #[serde(default)]
    pub encoder: EncoderConfig,
    #[serde(default)]
    pub quadrotor: QuadrotorConfig,
    #[serde(default = "default_robots", rename = "robot")]
    pub robots: Vec<RobotConfig>,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            world_id: default_world_id(),
            seed: 0,
            fine_step_ns: default_fine_step(),
            scenario: default_scenario(),
            encoder: EncoderConfig::default(),
            quadrotor: QuadrotorConfig::default(),
            robots: default_robots(),
        }
    }
}

impl WorldConfig {
    pub fn from_toml_str(text: &str) -> Result<Self, WorldError> {
        toml::from_str(text).map_err(|e| WorldError::ConfigParse(e.to_string()))
    }

    /// Encoder period \[ns\].
    pub fn encoder_period_ns(&self) -> u64 {
        1_000_000_000 / u64::from(self.encoder.rate_hz.max(1))
    }

    /// Everything `World::new` needs to hold, as a typed error.
    pub fn validate(&self) -> Result<(), WorldError> {
        let bad = |m: String| Err(WorldError::InvalidConfig(m));
        if self.fine_step_ns == 0 || self.fine_step_ns > 10_000_000 {
            return bad(format!(
                "fine_step_ns must be in 1..=10_000_000, got {}",
                self.fine_step_ns
            ));
        }
        let e = &self.encoder;
        if e.rate_hz == 0 || !1_000_000_000u64.is_multiple_of(u64::from(e.rate_hz)) {
            return bad(format!(
                "encoder rate_hz must divide 1e9, got {}",
                e.rate_hz
            ));
        }
        if !self.encoder_period_ns().is_multiple_of(self.fine_step_ns) {
            return bad(format!(
                "encoder period {} ns is not a multiple of fine_step_ns {}",
                self.encoder_period_ns(),
                self.fine_step_ns
            ));
        }
        if e.counts_per_rev == 0 {
            return bad("encoder counts_per_rev must be ≥ 1".into());
        }
        if !(e.noise_std_counts.is_finite() && e.noise_std_counts >= 0.0) {
            return bad(format!(
                "encoder noise_std_counts must be finite and ≥ 0, got {}",
                e.noise_std_counts
            ));
        }
        for (i, r) in self.robots.iter().enumerate() {
            if r.id.is_empty() {
                return bad(format!("robot {i} has an empty id"));
            }
            if self.robots[..i].iter().any(|o| o.id == r.id) {
                return bad(format!("robot id {:?} appears twice", r.id));
            }
            if !r.initial.to_state().iter().all(|v| v.is_finite()) {
                return bad(format!("robot {:?} initial state is not finite", r.id));
            }
            if !r.truth_params().is_valid() {
                return bad(format!("robot {:?} truth parameters are not valid", r.id));
            }
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderConfig {
    #[serde(default = "default_rate")]
    pub rate_hz: u32,
    #[serde(default = "default_cpr")]
    pub counts_per_rev: u32,
    #[serde(default)]
    pub noise_std_counts: f64,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self {
            rate_hz: default_rate(),
            counts_per_rev: default_cpr(),
            noise_std_counts: 0.0,
        }
    }
}

/// One ground robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    pub id: String,
    #[serde(default)]
    pub initial: InitialState,
    /// Full truth parameters replacing Table 3.2.
    #[serde(default)]
    pub params: Option<DdrParams>,
    /// Factors applied to the truth parameters.
    #[serde(default)]
    pub scale: ParamScale,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            id: "ugv0".into(),
            initial: InitialState::default(),
            params: None,
            scale: ParamScale::default(),
        }
    }
}

impl RobotConfig {
    /// `params` (or Table 3.2) times `scale`.
    pub fn truth_params(&self) -> DdrParams {
        self.scale
            .apply(&self.params.unwrap_or_else(DdrParams::thesis))
    }
}

/// Initial DDR state (Table 8.5 defaults: all zero).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialState {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    pub i_r_a: f64,
    pub omega_r_radps: f64,
    pub e_r_rad: f64,
    pub i_l_a: f64,
    pub omega_l_radps: f64,
    pub e_l_rad: f64,
}

impl InitialState {
    /// In the order of `atoc_control::ddr::idx`.
    pub fn to_state(&self) -> DdrState {
        DdrState::from([
            self.x_m,
            self.y_m,
            self.theta_rad,
            self.i_r_a,
            self.omega_r_radps,
            self.e_r_rad,
            self.i_l_a,
            self.omega_l_radps,
            self.e_l_rad,
        ])
    }
}

/// Multiplicative deviations of the truth from the nominal parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamScale {
    #[serde(default = "one")]
    pub resistance: f64,
    #[serde(default = "one")]
    pub inductance: f64,
    #[serde(default = "one")]
    pub motor_constant: f64,
    #[serde(default = "one")]
    pub friction: f64,
    #[serde(default = "one")]
    pub inertia: f64,
    #[serde(default = "one")]
    pub wheel_radius: f64,
    #[serde(default = "one")]
    pub axle_length: f64,
}

impl Default for ParamScale {
    fn default() -> Self {
        Self {
            resistance: 1.0,
            inductance: 1.0,
            motor_constant: 1.0,
            friction: 1.0,
            inertia: 1.0,
            wheel_radius: 1.0,
            axle_length: 1.0,
        }
    }
}

impl ParamScale {
    pub fn apply(&self, p: &DdrParams) -> DdrParams {
        let wheel = |w: &atoc_control::WheelParams| atoc_control::WheelParams {
            resistance_ohm: w.resistance_ohm * self.resistance,
            inductance_h: w.inductance_h * self.inductance,
            motor_constant: w.motor_constant * self.motor_constant,
            friction: w.friction * self.friction,
            inertia_kg_m2: w.inertia_kg_m2 * self.inertia,
            ..*w
        };
        DdrParams {
            right: wheel(&p.right),
            left: wheel(&p.left),
            wheel_radius_m: p.wheel_radius_m * self.wheel_radius,
            axle_length_m: p.axle_length_m * self.axle_length,
        }
    }
}
