//! Scoring a chase from the truth: planar distance between the quadrotor's ground projection
//! and the robot, and heading alignment modulo π (Problem 5.1.1: 5.1.5a, 5.1.5b). world-sim
//! scores every truth sample it publishes, so a chase is scored the same way in one process,
//! across processes and in containers.
//!
//! # The landing
//! The chase exists so that the quadrotor can land on the robot. Every scenario ends with its
//! descent (`[descent]` of the scenario format): the reference holds its final ground point
//! and lowers the quadrotor to `descent.altitude_m` (the robot's landing deck) over
//! `descent.duration_s`. *Touchdown* is the instant that descent ends, `t_td` =
//! [`crate::Scenario::touchdown_s`], the scenario's end. [`LandingProbe`] takes the first
//! truth sample at or after `t_td` and scores it ([`LandingScore`]): the horizontal offset
//! between the quadrotor and the robot's centre, and their relative velocity (the
//! quadrotor's world velocity minus the robot's planar one, `v [cos θ, sin θ, 0]` with
//! `v = r (ω_r + ω_l) / 2`, 3.1.6). A run that ends before `t_td` (a shorter `duration_s`, a
//! shutdown) has no landing score.

use serde::{Deserialize, Serialize};

/// How a chase is scored (the `[score]` table of world-sim's configuration).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScoreConfig {
    /// Errors count from this simulated time on \[s\] (default 5: the start-up transient).
    pub transient_s: f64,
    /// Below this planar target speed the heading of motion is undefined and not scored
    /// \[m/s\] (default 0.1).
    pub heading_min_speed_mps: f64,
}

impl Default for ScoreConfig {
    fn default() -> Self {
        Self {
            transient_s: 5.0,
            heading_min_speed_mps: 0.1,
        }
    }
}

/// Heading alignment error modulo π, in [−π/2, π/2): 0 when the robot is aligned with the
/// target's direction of motion either way round (5.1.5b).
pub fn alignment_error_rad(theta_target_rad: f64, theta_robot_rad: f64) -> f64 {
    let half = std::f64::consts::FRAC_PI_2;
    let pi = std::f64::consts::PI;
    (theta_target_rad - theta_robot_rad + half).rem_euclid(pi) - half
}

/// Accumulates the errors of one robot after a transient.
#[derive(Debug, Clone)]
pub struct ChaseMetrics {
    transient_s: f64,
    /// Below this planar target speed the heading of motion is undefined (3.2.13's ε_v).
    min_speed_mps: f64,
    pos_sq_sum: f64,
    pos_max: f64,
    pos_n: u64,
    head_sq_sum: f64,
    head_n: u64,
}

/// JSON has no NaN: an RMS of no samples is written `null` and read back as NaN.
fn nan_from_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ChaseScore {
    #[serde(deserialize_with = "nan_from_null")]
    pub position_error_rms_m: f64,
    pub position_error_max_m: f64,
    #[serde(deserialize_with = "nan_from_null")]
    pub heading_error_rms_rad: f64,
    pub samples: u64,
    pub heading_samples: u64,
}

impl ChaseMetrics {
    pub fn from_config(c: &ScoreConfig) -> Self {
        Self::new(c.transient_s, c.heading_min_speed_mps)
    }

    pub fn new(transient_s: f64, min_speed_mps: f64) -> Self {
        Self {
            transient_s,
            min_speed_mps,
            pos_sq_sum: 0.0,
            pos_max: 0.0,
            pos_n: 0,
            head_sq_sum: 0.0,
            head_n: 0,
        }
    }

    /// One sample: the UAV's position and world velocity, the robot's pose, at time `t_s`.
    pub fn add(&mut self, t_s: f64, uav_xy: [f64; 2], uav_vxy: [f64; 2], ugv_pose: [f64; 3]) {
        if t_s < self.transient_s {
            return;
        }
        let values = [
            uav_xy[0],
            uav_xy[1],
            uav_vxy[0],
            uav_vxy[1],
            ugv_pose[0],
            ugv_pose[1],
            ugv_pose[2],
        ];
        if !values.iter().all(|v| v.is_finite()) {
            return;
        }
        let d = (uav_xy[0] - ugv_pose[0]).hypot(uav_xy[1] - ugv_pose[1]);
        self.pos_sq_sum += d * d;
        self.pos_max = self.pos_max.max(d);
        self.pos_n += 1;
        if uav_vxy[0].hypot(uav_vxy[1]) >= self.min_speed_mps {
            let e = alignment_error_rad(uav_vxy[1].atan2(uav_vxy[0]), ugv_pose[2]);
            self.head_sq_sum += e * e;
            self.head_n += 1;
        }
    }

    pub fn score(&self) -> ChaseScore {
        let rms = |s: f64, n: u64| {
            if n == 0 {
                f64::NAN
            } else {
                (s / n as f64).sqrt()
            }
        };
        ChaseScore {
            position_error_rms_m: rms(self.pos_sq_sum, self.pos_n),
            position_error_max_m: self.pos_max,
            heading_error_rms_rad: rms(self.head_sq_sum, self.head_n),
            samples: self.pos_n,
            heading_samples: self.head_n,
        }
    }
}

/// The chase at touchdown (module docs).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LandingScore {
    /// Time of the truth sample scored (the first at or after touchdown) \[s\].
    pub t_s: f64,
    /// Horizontal distance between the quadrotor and the robot's centre \[m\].
    pub offset_m: f64,
    /// `|v_uav − v_ugv|`, all three axes (the robot's vertical velocity is 0) \[m/s\].
    pub relative_speed_mps: f64,
    /// `|v_uav,xy − v_ugv|` \[m/s\].
    pub horizontal_relative_speed_mps: f64,
    /// The quadrotor's altitude then \[m\].
    pub uav_altitude_m: f64,
}

/// One instant of the truth for [`LandingProbe`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingSample {
    pub t_s: f64,
    pub uav_position_m: [f64; 3],
    pub uav_velocity_mps: [f64; 3],
    pub ugv_xy_m: [f64; 2],
    /// The robot's planar world velocity \[m/s\].
    pub ugv_velocity_mps: [f64; 2],
}

impl LandingSample {
    /// The score of this instant.
    pub fn score(&self) -> LandingScore {
        let (p, v) = (self.uav_position_m, self.uav_velocity_mps);
        let dvx = v[0] - self.ugv_velocity_mps[0];
        let dvy = v[1] - self.ugv_velocity_mps[1];
        let horizontal = dvx.hypot(dvy);
        LandingScore {
            t_s: self.t_s,
            offset_m: (p[0] - self.ugv_xy_m[0]).hypot(p[1] - self.ugv_xy_m[1]),
            relative_speed_mps: horizontal.hypot(v[2]),
            horizontal_relative_speed_mps: horizontal,
            uav_altitude_m: p[2],
        }
    }
}

/// Keeps the first sample at or after touchdown (module docs).
#[derive(Debug, Clone)]
pub struct LandingProbe {
    touchdown_s: f64,
    score: Option<LandingScore>,
}

/// Slack on the touchdown time: samples are stamped in whole nanoseconds.
const TOUCHDOWN_SLACK_S: f64 = 1e-9;

impl LandingProbe {
    pub fn new(touchdown_s: f64) -> Self {
        Self {
            touchdown_s,
            score: None,
        }
    }

    pub fn touchdown_s(&self) -> f64 {
        self.touchdown_s
    }

    /// Offers one sample; the first finite one at or after touchdown is kept.
    pub fn add(&mut self, s: &LandingSample) {
        if self.score.is_some() || s.t_s < self.touchdown_s - TOUCHDOWN_SLACK_S {
            return;
        }
        let finite = s
            .uav_position_m
            .iter()
            .chain(&s.uav_velocity_mps)
            .chain(&s.ugv_xy_m)
            .chain(&s.ugv_velocity_mps)
            .chain([&s.t_s])
            .all(|v| v.is_finite());
        if finite {
            self.score = Some(s.score());
        }
    }

    /// `None` until touchdown was reached.
    pub fn score(&self) -> Option<LandingScore> {
        self.score
    }
}

/// The RMS over all samples of several RMS figures, each `(rms, samples)`; NaN with none.
pub fn pooled_rms<'a>(
    scores: impl IntoIterator<Item = &'a ChaseScore>,
    pick: impl Fn(&ChaseScore) -> (f64, u64),
) -> f64 {
    let (mut sum, mut n) = (0.0, 0u64);
    for s in scores {
        let (rms, k) = pick(s);
        if k > 0 {
            sum += rms * rms * k as f64;
            n += k;
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn alignment_is_modulo_pi() {
        for base in [-3.0, -1.0, 0.0, 0.5, 2.0] {
            assert!(alignment_error_rad(base, base).abs() < 1e-12);
            assert!(alignment_error_rad(base + PI, base).abs() < 1e-12);
            assert!(alignment_error_rad(base - 3.0 * PI, base).abs() < 1e-9);
            assert!((alignment_error_rad(base + 0.3, base) - 0.3).abs() < 1e-12);
            assert!((alignment_error_rad(base + PI - 0.3, base) + 0.3).abs() < 1e-12);
        }
    }

    #[test]
    fn rms_over_samples_after_transient() {
        let mut m = ChaseMetrics::new(1.0, 0.05);
        // Before the transient: ignored however large.
        m.add(0.5, [10.0, 0.0], [1.0, 0.0], [0.0, 0.0, 0.0]);
        // Errors of 0.3 and 0.4 m: RMS = sqrt((0.09 + 0.16) / 2).
        m.add(1.0, [0.3, 0.0], [1.0, 0.0], [0.0, 0.0, 0.1]);
        m.add(2.0, [0.0, 0.4], [0.0, 0.0], [0.0, 0.0, 0.0]);
        let s = m.score();
        assert_eq!(s.samples, 2);
        assert!((s.position_error_rms_m - (0.125f64).sqrt()).abs() < 1e-12);
        assert!((s.position_error_max_m - 0.4).abs() < 1e-12);
        // Heading counted only while the target moves.
        assert_eq!(s.heading_samples, 1);
        assert!((s.heading_error_rms_rad - 0.1).abs() < 1e-12);
    }

    #[test]
    fn an_empty_score_survives_json() {
        let s = ChaseMetrics::new(0.0, 0.1).score();
        let text = serde_json::to_string(&s).unwrap();
        assert!(text.contains("\"position_error_rms_m\":null"), "{text}");
        let back: ChaseScore = serde_json::from_str(&text).unwrap();
        assert!(back.position_error_rms_m.is_nan() && back.heading_error_rms_rad.is_nan());
        assert_eq!(back.samples, 0);
    }

    /// A synthetic run with a known answer: the quadrotor descends along a circle of radius
    /// ρ at angular rate Ω around the origin, the robot drives straight along x at speed u
    /// from x₀. At touchdown T the offset and the relative velocity follow in closed form.
    #[test]
    fn landing_is_scored_at_the_first_sample_after_touchdown() {
        let (rho, om, u, x0, vz) = (0.05, 0.4, 0.03, -0.2, -0.1);
        let touchdown = 7.3;
        let uav = |t: f64| {
            let (s, c) = (om * t).sin_cos();
            (
                [rho * c, rho * s, 1.0 + vz * t],
                [-rho * om * s, rho * om * c, vz],
            )
        };
        let mut probe = LandingProbe::new(touchdown);
        let dt = 0.01;
        for k in 0..1000 {
            let t = k as f64 * dt;
            let (p, v) = uav(t);
            probe.add(&LandingSample {
                t_s: t,
                uav_position_m: p,
                uav_velocity_mps: v,
                ugv_xy_m: [x0 + u * t, 0.0],
                ugv_velocity_mps: [u, 0.0],
            });
            if t < touchdown - 1e-6 {
                assert!(probe.score().is_none(), "scored before touchdown at {t}");
            }
        }
        let got = probe.score().expect("touchdown reached");
        // The sample grid hits 7.3 (up to rounding), so that is the instant scored.
        let t = got.t_s;
        assert!((t - touchdown).abs() < 1e-9, "{t}");
        let (c, s) = ((om * t).cos(), (om * t).sin());
        let (dx, dy) = (rho * c - (x0 + u * t), rho * s);
        assert!((got.offset_m - dx.hypot(dy)).abs() < 1e-12);
        let (dvx, dvy) = (-rho * om * s - u, rho * om * c);
        assert!((got.horizontal_relative_speed_mps - dvx.hypot(dvy)).abs() < 1e-12);
        let full = (dvx * dvx + dvy * dvy + vz * vz).sqrt();
        assert!((got.relative_speed_mps - full).abs() < 1e-12);
        assert!((got.uav_altitude_m - (1.0 + vz * t)).abs() < 1e-12);
    }

    #[test]
    fn a_run_that_stops_early_or_diverges_has_no_landing() {
        let sample = |t_s: f64, x: f64| LandingSample {
            t_s,
            uav_position_m: [x, 0.0, 0.3],
            uav_velocity_mps: [0.0; 3],
            ugv_xy_m: [0.0, 0.0],
            ugv_velocity_mps: [0.0, 0.0],
        };
        let mut probe = LandingProbe::new(10.0);
        probe.add(&sample(9.99, 0.5));
        assert!(probe.score().is_none());
        // A non-finite sample is skipped, the next finite one counts.
        probe.add(&sample(10.0, f64::NAN));
        assert!(probe.score().is_none());
        probe.add(&sample(10.01, 0.02));
        probe.add(&sample(10.02, 0.5));
        let s = probe.score().unwrap();
        assert_eq!(s.t_s, 10.01);
        assert!((s.offset_m - 0.02).abs() < 1e-15 && s.relative_speed_mps == 0.0);
        let back: LandingScore = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn pooled_rms_weights_by_samples() {
        let a = ChaseScore {
            position_error_rms_m: 0.3,
            position_error_max_m: 0.5,
            heading_error_rms_rad: 0.0,
            samples: 1,
            heading_samples: 0,
        };
        let b = ChaseScore {
            position_error_rms_m: 0.1,
            samples: 3,
            ..a.clone()
        };
        let p = pooled_rms([&a, &b], |s| (s.position_error_rms_m, s.samples));
        assert!((p - ((0.09 + 3.0 * 0.01) / 4.0f64).sqrt()).abs() < 1e-12);
        assert!(pooled_rms([&a], |s| (s.heading_error_rms_rad, s.heading_samples)).is_nan());
    }
}
