//! Weights and solver settings (serde, thesis values as defaults).
//!
//! Table 8.3 gives `c_d = 1.2·10⁴ 1/m²` and `c_θ = 5`; its `C_vω` and `R` entries are
//! illegible, so they are chosen here by a scale analysis of one stage's cost terms
//! (see [`NmpcWeights`]). Table 8.5 gives the input bounds ±10 rad/s and `T_s = 0.04 s`.

use serde::{Deserialize, Serialize};

use crate::error::NmpcError;

/// Cost weights of 6.3.6, `C_vω = diag(c_v, c_ω)`, `R = diag(r_right, r_left)`.
///
/// Scale analysis per stage, with the defaults: a 1 cm position error costs
/// `c_d·10⁻⁴ = 1.2`; a full heading misalignment costs at most `c_θ = 5` (0.1 rad: 0.05).
/// The speed term is the feed-forward that makes the agent move *with* the target: a
/// 0.1 m/s mismatch (the agent tops out at `r·ω_max = 0.34 m/s`) should weigh like ≈ 1 cm
/// of position error, so `c_v = 100 s²/m²` (0.1 m/s → 1.0); likewise 1 rad/s of yaw-rate
/// mismatch ≈ 1 cm, so `c_ω = 1 s²/rad²`. Both stay far below the position term during a
/// chase (1 m behind: 1.2·10⁴ against at most 100·0.34² ≈ 12), so position keeps priority
/// (5.1.5a). The input term only damps and regularises: `r = 10⁻³ s²/rad²` makes a
/// full-scale 10 rad/s input cost 0.1 (≈ 3 mm of position error), biasing a steady chase
/// speed by under 2 % (`c_v (v_t−v)² + 2r (v/r_w)²` is minimal at `v ≈ 0.983 v_t`), which
/// the position term corrects; it also makes every stage's input Hessian positive definite
/// so the last input is never free.
///
/// In closed loop, with camera noise on the target, that `r` lets the first input chatter
/// between the bounds (a third of the periods jump by more than 10 rad/s), which J_ωd (6.3.5)
/// is meant to prevent; the shipped `atoc run` config sets `r = 0.1` for the agent, which
/// tracks as well and gives a command the allocator can predict (docs/allocator.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NmpcWeights {
    /// Distance weight c_d [1/m²] (Table 8.3).
    pub c_d: f64,
    /// Alignment weight c_θ [-] (Table 8.3).
    pub c_theta: f64,
    /// Linear-speed weight, `C_vω[0,0]` [s²/m²].
    pub c_v: f64,
    /// Yaw-rate weight, `C_vω[1,1]` [s²/rad²].
    pub c_omega: f64,
    /// Right input weight, `R[0,0]` [s²/rad²].
    pub r_right: f64,
    /// Left input weight, `R[1,1]` [s²/rad²].
    pub r_left: f64,
}

impl Default for NmpcWeights {
    fn default() -> Self {
        Self {
            c_d: 1.2e4,
            c_theta: 5.0,
            c_v: 100.0,
            c_omega: 1.0,
            r_right: 1e-3,
            r_left: 1e-3,
        }
    }
}

impl NmpcWeights {
    pub fn validate(&self) -> Result<(), NmpcError> {
        let nonneg = [
            ("c_d", self.c_d),
            ("c_theta", self.c_theta),
            ("c_v", self.c_v),
            ("c_omega", self.c_omega),
        ];
        for (name, value) in nonneg {
            if !value.is_finite() || value < 0.0 {
                return Err(NmpcError::BadWeight {
                    name,
                    value,
                    why: "must be finite and non-negative",
                });
            }
        }
        for (name, value) in [("r_right", self.r_right), ("r_left", self.r_left)] {
            if !value.is_finite() || value <= 0.0 {
                return Err(NmpcError::BadWeight {
                    name,
                    value,
                    why: "must be finite and positive (keeps every stage QP strictly convex)",
                });
            }
        }
        Ok(())
    }
}

/// Which second-order information the solver's backward pass uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HessianMode {
    /// Gauss–Newton: residual Jacobians only (always convex stage QPs).
    GaussNewton,
    /// Exact second order (heading curvature of sin², position curvature of the RK4 step),
    /// falling back to Gauss–Newton on stages where it is not positive definite.
    Exact,
}

/// Everything the solver needs besides the model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NmpcConfig {
    pub weights: NmpcWeights,
    /// Lower wheel-speed bound ω_min [rad/s] (Table 8.5).
    pub omega_min_radps: f64,
    /// Upper wheel-speed bound ω_max [rad/s] (Table 8.5).
    pub omega_max_radps: f64,
    /// Controller sample time T_s, seconds (Table 8.5).
    pub ts_s: f64,
    /// Largest horizon accepted (the thesis uses 10, 30, 60, 100).
    pub max_horizon: usize,
    /// Iteration budget of one solve.
    pub max_iterations: u32,
    /// Time budget of one solve in seconds, measured with the `Clock` passed to `solve`.
    pub max_time_s: Option<f64>,
    /// Relative tolerance on the projected gradient: a solve converges when
    /// `‖P(u − ∇J(u)) − u‖∞ ≤ tolerance · (1 + J(u))` (see the crate docs).
    pub tolerance: f64,
    /// Second-order information used by the solver.
    pub hessian: HessianMode,
}

impl Default for NmpcConfig {
    fn default() -> Self {
        Self {
            weights: NmpcWeights::default(),
            omega_min_radps: -10.0,
            omega_max_radps: 10.0,
            ts_s: 0.04,
            max_horizon: 200,
            max_iterations: 100,
            max_time_s: None,
            tolerance: 1e-8,
            hessian: HessianMode::Exact,
        }
    }
}

/// Hard cap on `max_horizon` (keeps workspace tables bounded).
pub const HORIZON_CAP: usize = 10_000;
/// Most RK4 substeps per sample time accepted (Algorithm 1); beyond, `T_s` is rejected.
pub const MAX_SUBSTEPS: usize = 256;

impl NmpcConfig {
    pub fn validate(&self) -> Result<(), NmpcError> {
        self.weights.validate()?;
        let (lo, hi) = (self.omega_min_radps, self.omega_max_radps);
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(NmpcError::BadBounds { min: lo, max: hi });
        }
        if !(self.ts_s.is_finite() && self.ts_s > 0.0) {
            return Err(NmpcError::BadTs { ts_s: self.ts_s });
        }
        if self.max_horizon == 0 || self.max_horizon > HORIZON_CAP {
            return Err(NmpcError::BadSetting {
                name: "max_horizon",
                value: self.max_horizon as f64,
                why: "must be in 1..=10000",
            });
        }
        if self.max_iterations == 0 {
            return Err(NmpcError::BadSetting {
                name: "max_iterations",
                value: 0.0,
                why: "must be at least 1",
            });
        }
        if let Some(t) = self.max_time_s
            && !(t.is_finite() && t > 0.0)
        {
            return Err(NmpcError::BadSetting {
                name: "max_time_s",
                value: t,
                why: "must be positive and finite",
            });
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(NmpcError::BadSetting {
                name: "tolerance",
                value: self.tolerance,
                why: "must be positive and finite",
            });
        }
        Ok(())
    }

    /// Checks the sample time against the model's RK4 bound: at most [`MAX_SUBSTEPS`].
    pub fn check_model(&self, model: &atoc_control::DdrModel) -> Result<(), NmpcError> {
        if model.substeps_for(self.ts_s) > MAX_SUBSTEPS {
            return Err(NmpcError::BadTs { ts_s: self.ts_s });
        }
        Ok(())
    }

    /// Checks a horizon against `1..=max_horizon`.
    pub fn check_horizon(&self, horizon: usize) -> Result<(), NmpcError> {
        if horizon == 0 || horizon > self.max_horizon {
            Err(NmpcError::HorizonOutOfRange {
                horizon,
                max: self.max_horizon,
            })
        } else {
            Ok(())
        }
    }
}
