//! Assumption 1 of 5.1: the target's ground projection must not outrun the agent.
//!
//! With wheel radius r, axle length d and wheel-speed limit ω_max (Table 3.2, Table 8.5) the
//! wheel speeds of a unicycle motion (v, ω) are `v/r ± d ω/(2r)` (uni2DDR, 3.1.6), so the
//! agent can follow it iff `|v|/r + d|ω|/(2r) ≤ ω_max`. That bound implies the two separate
//! ones `|v| ≤ r ω_max` (= 0.34 m/s) and `|ω| ≤ 2 r ω_max / d` (≈ 4.12 rad/s). All three are
//! checked with the limit scaled by `1 − margin` (default margin 10 %: the agent needs spare
//! speed to catch up after lagging), on the reference sampled every [`CHECK_STEP_S`]:
//! `v_t = |ṗ_xy|` (3.2.10c) and `ω_t = (ẋ ÿ − ẏ ẍ)/v_t²` (3.2.12). Below
//! [`ActuationLimits::stationary_speed_mps`] the target counts as stationary and ω_t is not
//! checked: the heading of a near-zero velocity is not a motion the agent must follow (the
//! same reasoning as ε_v in 3.2.13).

use atoc_control::check::{InvalidValue, all_finite, non_negative, positive};
use serde::{Deserialize, Serialize};

use crate::error::ScenarioError;
use crate::trajectory::Trajectory;

/// Sampling step of the check \[s\].
pub const CHECK_STEP_S: f64 = 0.01;

/// The agent's capability, as the scenario check sees it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuationLimits {
    /// r \[m\] (Table 3.2).
    pub wheel_radius_m: f64,
    /// d \[m\] (Table 3.2).
    pub axle_length_m: f64,
    /// ω_max \[rad/s\] (Table 8.5).
    pub wheel_speed_max_radps: f64,
    /// Fraction of the limits kept in reserve.
    pub margin: f64,
    /// Below this ground speed ω_t is not checked \[m/s\].
    pub stationary_speed_mps: f64,
}

impl Default for ActuationLimits {
    fn default() -> Self {
        Self::thesis()
    }
}

impl ActuationLimits {
    /// Table 3.2 geometry, Table 8.5 ω_max = 10 rad/s, 10 % margin, 0.02 m/s stationary.
    pub const fn thesis() -> Self {
        Self {
            wheel_radius_m: 0.034,
            axle_length_m: 0.165,
            wheel_speed_max_radps: 10.0,
            margin: 0.1,
            stationary_speed_mps: 0.02,
        }
    }

    fn usable(&self) -> f64 {
        (1.0 - self.margin) * self.wheel_speed_max_radps
    }
    /// `(1 − margin) r ω_max` \[m/s\].
    pub fn speed_limit_mps(&self) -> f64 {
        self.usable() * self.wheel_radius_m
    }
    /// `(1 − margin) 2 r ω_max / d` \[rad/s\].
    pub fn turn_rate_limit_radps(&self) -> f64 {
        self.usable() * 2.0 * self.wheel_radius_m / self.axle_length_m
    }
    /// Largest wheel speed a motion (v, ω) needs: `|v|/r + d|ω|/(2r)` \[rad/s\].
    pub fn wheel_speed_needed(&self, v_mps: f64, omega_radps: f64) -> f64 {
        v_mps.abs() / self.wheel_radius_m
            + self.axle_length_m * omega_radps.abs() / (2.0 * self.wheel_radius_m)
    }

    pub(crate) fn validate(&self) -> Result<(), ScenarioError> {
        let at = ScenarioError::at("actuation limits");
        positive("wheel_radius_m", self.wheel_radius_m).map_err(at)?;
        positive("axle_length_m", self.axle_length_m).map_err(at)?;
        positive("wheel_speed_max_radps", self.wheel_speed_max_radps).map_err(at)?;
        non_negative("stationary_speed_mps", self.stationary_speed_mps).map_err(at)?;
        if !(0.0..1.0).contains(&self.margin) {
            return Err(at(InvalidValue {
                field: "margin".into(),
                value: self.margin,
                expected: "in [0, 1)",
            }));
        }
        Ok(())
    }
}

/// Peaks of the ground projection over the whole scenario.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ActuationReport {
    pub max_speed_mps: f64,
    pub max_turn_rate_radps: f64,
    pub max_wheel_speed_radps: f64,
    /// `max_wheel_speed / ω_max` (≤ 1 − margin when the check passes).
    pub max_wheel_fraction: f64,
}

/// Check the trajectory against the limits; the first violation names its segment.
pub fn check(traj: &Trajectory, lim: &ActuationLimits) -> Result<ActuationReport, ScenarioError> {
    lim.validate()?;
    let mut rep = ActuationReport::default();
    let n = (traj.end_s() / CHECK_STEP_S).ceil() as usize;
    for k in 0..=n {
        let t = (k as f64 * CHECK_STEP_S).min(traj.end_s());
        let g = traj.ground(t);
        let v = g.v.norm();
        let omega = if v >= lim.stationary_speed_mps {
            (g.v[0] * g.a[1] - g.v[1] * g.a[0]) / (v * v)
        } else {
            0.0
        };
        let wheel = lim.wheel_speed_needed(v, omega);
        let fail = |quantity, value, limit, unit| ScenarioError::Actuation {
            segment: traj.label_at(t).to_string(),
            t_s: t,
            quantity,
            value,
            limit,
            unit,
            detail: format!(
                "v_t = {v:.4} m/s, ω_t = {omega:.4} rad/s; agent r = {} m, d = {} m, ω_max = {} rad/s, margin {} %",
                lim.wheel_radius_m,
                lim.axle_length_m,
                lim.wheel_speed_max_radps,
                lim.margin * 100.0
            ),
        };
        if let Err(value) = all_finite("v_t, ω_t", &[v, omega]) {
            return Err(ScenarioError::Invalid {
                what: format!("{} at t = {t} s", traj.label_at(t)),
                value,
            });
        }
        if v > lim.speed_limit_mps() {
            return Err(fail("ground speed", v, lim.speed_limit_mps(), "m/s"));
        }
        if omega.abs() > lim.turn_rate_limit_radps() {
            return Err(fail(
                "ground turn rate",
                omega.abs(),
                lim.turn_rate_limit_radps(),
                "rad/s",
            ));
        }
        if wheel > lim.usable() {
            return Err(fail(
                "wheel speed |v|/r + d|ω|/(2r)",
                wheel,
                lim.usable(),
                "rad/s",
            ));
        }
        rep.max_speed_mps = rep.max_speed_mps.max(v);
        rep.max_turn_rate_radps = rep.max_turn_rate_radps.max(omega.abs());
        rep.max_wheel_speed_radps = rep.max_wheel_speed_radps.max(wheel);
    }
    rep.max_wheel_fraction = rep.max_wheel_speed_radps / lim.wheel_speed_max_radps;
    Ok(rep)
}
