//! What the training-data generator is asked for (Algorithms 2 and 3 of 7.1.1.2): the
//! `[generator]` table of `atoc train`'s TOML, recorded in every dataset's metadata.

use serde::{Deserialize, Serialize};

use crate::error::AllocatorError;

/// Algorithm 2: random configurations (target at the origin, heading 0; agent random), each
/// evolved `evolution_steps` control periods under its own solution (7.1.1.2 a–d).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomConfig {
    /// iter_e: solves per episode (the first one cold, the next warm from the shifted
    /// previous solution, as the agent does).
    pub evolution_steps: u32,
    /// Agent distance from the target, uniform in the disc of this radius \[m\].
    pub max_distance_m: f64,
    /// |v_t| ≤ this fraction of what the wheels allow (assumption b) \[-\].
    pub target_speed_fraction: f64,
    /// Standard deviation of the wheel current around the friction-balancing value 7.1.8 \[A\].
    pub current_sigma_a: f64,
    /// PI integral states e_r, e_l uniform in ±this \[rad\] (assumption d).
    pub integral_max_rad: f64,
}

impl Default for RandomConfig {
    fn default() -> Self {
        Self {
            evolution_steps: 10,
            max_distance_m: 1.0,
            target_speed_fraction: 0.9,
            current_sigma_a: 0.1,
            integral_max_rad: 0.5,
        }
    }
}

/// Algorithm 3: samples around the points of a target trajectory (given by the caller, e.g. a
/// world-sim scenario's ground projection at the control period).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EducatedConfig {
    /// iter_s: samples per trajectory point.
    pub samples_per_point: u32,
    /// Table 7.1: standard deviations of the spread around the trajectory, in the state
    /// order x, y, θ, i_r, ω_r, e_r, i_l, ω_l, e_l. Algorithm 3 writes `N(0, diag(σ))`, but the
    /// table gives σ in m, rad, A, rad/s (not squared units), so these are standard deviations:
    /// the agent starts within a millimetre of the target, as in the closed loop once tracking.
    /// (Read as variances, the spread is 2.6 cm and 81 % of the first inputs saturate: no
    /// function of the 7.1.1.3 features, which carry no direction to the target, predicts them.)
    pub sigma: [f64; 9],
    /// Start the solve from the input that keeps pace with the target (the agent always
    /// warm-starts, so its solve times are those of a good start), or cold (thesis 8.1).
    pub warm_from_target: bool,
    /// Closed loop instead of independent draws: the point's samples are the successive
    /// states of a robot that starts at one draw and chases the trajectory from that point
    /// on, each period driven by the first input of a horizon drawn uniformly from the
    /// candidates, and solving from the previous solutions shifted. These are the states the
    /// allocator meets in the loop; independent draws around the trajectory are not.
    pub closed_loop: bool,
    /// Closed loop only: standard deviations of the noise on the target the solver sees, in
    /// the order x, y, θ, v, ω [m, m, rad, m/s, rad/s] (the camera's estimation error).
    pub target_sigma: [f64; 5],
}

impl Default for EducatedConfig {
    fn default() -> Self {
        Self {
            samples_per_point: 10,
            sigma: [7e-4, 7e-4, 10.1e-3, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1],
            warm_from_target: true,
            closed_loop: false,
            target_sigma: [0.0; 5],
        }
    }
}

/// The whole generator (the `[generator]` table of `atoc train`'s TOML).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorConfig {
    pub seed: u64,
    /// Candidate horizons (7.1.1).
    pub horizons: Vec<u16>,
    /// Samples per horizon, training plus validation (thesis: 12024 + 1336 = 13360).
    pub samples_per_horizon: u32,
    /// Fraction of groups held out for validation (thesis: 1336/13360 = 0.1).
    pub validation_fraction: f64,
    /// Fraction of samples from Algorithm 3; the rest from Algorithm 2. Default 1.0, as the
    /// thesis reports its GPs on Algorithm 3 data. Random configurations are far from the
    /// target, where the first input saturates in a direction the 7.1.1.3 features do not
    /// carry. Measured on the thesis scenario: with 20 % of them, the input RMSE rose from
    /// 0.5–1.4 to 3.3–6 rad/s, and the time saved fell from 50 % to 32 %.
    pub educated_fraction: f64,
    /// Solves per sample, keeping the shortest time (the solutions are identical): scheduler
    /// and cache noise on a shared machine only ever adds time, and a single outlier of
    /// hundreds of ms in the targets of a GP stalls its fit and biases its mean.
    pub timing_repeats: u32,
    pub random: RandomConfig,
    pub educated: EducatedConfig,
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        Self {
            seed: 2024,
            horizons: vec![10, 30, 60, 100],
            samples_per_horizon: 13360,
            validation_fraction: 0.1,
            educated_fraction: 1.0,
            timing_repeats: 2,
            random: RandomConfig::default(),
            educated: EducatedConfig::default(),
        }
    }
}

/// Largest horizon the generator accepts (the thesis uses at most 100).
pub const MAX_GENERATOR_HORIZON: u16 = 200;

fn check_finite_nonneg(field: &'static str, v: f64) -> Result<(), AllocatorError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(AllocatorError::invalid(
            field,
            format!("{v} must be finite and >= 0"),
        ))
    }
}

fn check_unit_closed(field: &'static str, v: f64) -> Result<(), AllocatorError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(AllocatorError::invalid(field, format!("{v} not in [0, 1]")))
    }
}

impl GeneratorConfig {
    /// Checks every field; `generate` calls it first.
    pub fn validate(&self) -> Result<(), AllocatorError> {
        if self.horizons.is_empty() {
            return Err(AllocatorError::invalid("horizons", "empty"));
        }
        for (i, &n) in self.horizons.iter().enumerate() {
            if !(1..=MAX_GENERATOR_HORIZON).contains(&n) {
                return Err(AllocatorError::invalid(
                    "horizons",
                    format!("{n} not in 1..={MAX_GENERATOR_HORIZON}"),
                ));
            }
            if self.horizons[..i].contains(&n) {
                return Err(AllocatorError::invalid(
                    "horizons",
                    format!("{n} listed twice"),
                ));
            }
        }
        if self.samples_per_horizon == 0 {
            return Err(AllocatorError::invalid(
                "samples_per_horizon",
                "must be > 0",
            ));
        }
        let f = self.validation_fraction;
        if !(f > 0.0 && f < 1.0) {
            return Err(AllocatorError::invalid(
                "validation_fraction",
                format!("{f} not in (0, 1)"),
            ));
        }
        check_unit_closed("educated_fraction", self.educated_fraction)?;
        if self.timing_repeats == 0 {
            return Err(AllocatorError::invalid("timing_repeats", "must be ≥ 1"));
        }
        let r = &self.random;
        if r.evolution_steps == 0 {
            return Err(AllocatorError::invalid(
                "random.evolution_steps",
                "must be > 0",
            ));
        }
        check_finite_nonneg("random.max_distance_m", r.max_distance_m)?;
        check_unit_closed("random.target_speed_fraction", r.target_speed_fraction)?;
        check_finite_nonneg("random.current_sigma_a", r.current_sigma_a)?;
        check_finite_nonneg("random.integral_max_rad", r.integral_max_rad)?;
        if self.educated.samples_per_point == 0 {
            return Err(AllocatorError::invalid(
                "educated.samples_per_point",
                "must be > 0",
            ));
        }
        for &v in &self.educated.sigma {
            check_finite_nonneg("educated.sigma", v)?;
        }
        for &v in &self.educated.target_sigma {
            check_finite_nonneg("educated.target_sigma", v)?;
        }
        Ok(())
    }

    /// Solves one generation performs: `samples_per_horizon × horizons` (the total of the
    /// progress callback).
    pub fn total_solves(&self) -> u64 {
        u64::from(self.samples_per_horizon) * self.horizons.len() as u64
    }

    /// Samples per horizon from Algorithm 3: `round(S · educated_fraction)`.
    pub fn educated_samples(&self) -> u32 {
        self.share_of_samples(self.educated_fraction)
    }

    /// Samples per horizon from Algorithm 2 (the rest).
    pub fn random_samples(&self) -> u32 {
        self.samples_per_horizon - self.educated_samples()
    }

    /// Algorithm 2 episodes: `⌈n_rand / evolution_steps⌉`.
    pub fn random_episodes(&self) -> u32 {
        self.random_samples()
            .div_ceil(self.random.evolution_steps.max(1))
    }

    /// Algorithm 3 trajectory points: `⌈n_edu / samples_per_point⌉`.
    pub fn educated_points(&self) -> u32 {
        self.educated_samples()
            .div_ceil(self.educated.samples_per_point.max(1))
    }

    /// Validation samples per horizon the split aims at: `round(S · validation_fraction)`.
    pub fn validation_target(&self) -> u32 {
        self.share_of_samples(self.validation_fraction)
    }

    /// `round(S · fraction)` samples per horizon, `fraction` clamped to `[0, 1]`.
    fn share_of_samples(&self, fraction: f64) -> u32 {
        let s = self.samples_per_horizon;
        let n = (f64::from(s) * fraction.clamp(0.0, 1.0)).round();
        (n as u32).min(s)
    }
}
