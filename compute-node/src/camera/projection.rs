//! The quadrotor projection onto the unicycle space (3.2.1), from the filtered planar
//! velocity `[v_x, v_y]` at each estimate time `t_k`:
//!
//! ```text
//! v_t(k)   = √(v_x² + v_y²)                                     (3.2.10c)
//! θ_raw(k) = θ_raw(k−1)                     if v_t(k) ≤ ε_v     (3.2.13, the hold)
//!          = unwrap(atan2(v_y, v_x))        otherwise           (3.2.10d, unwrapped)
//! θ_t(k)   = Butterworth(θ_raw)(k)
//! ω_t(k)   = (θ_t(k) − θ_t(k−1)) / (t_k − t_{k−1})             (3.2.12 needs the input: unknown)
//! ```
//!
//! `unwrap` picks the 2π branch nearest θ_raw(k−1), so θ_t is continuous across ±π. The
//! filter runs at the camera rate: after a gap of `n` frame periods (dropouts) it is stepped
//! `n` times on the straight line between the two raw headings; a gap longer than `max_gap_s`
//! restarts it at the new heading (ω_t = 0). Before the first speed above ε_v there is no
//! heading: θ_t = ω_t = 0 and `heading_valid` is false.
//!
//! With `heading_chi2 > 0` and a position estimate ([`Projection::update_at`]), "v_t(k) > ε_v"
//! also needs the target to be moving by the motion test of [`super::motion`], and the fix
//! where a stopped target sets off restarts the filter at that fix's heading (ω_t = 0), as a
//! long gap does.

use atoc_control::angle::unwrap_near;

use super::butterworth::Butterworth2;
use super::config::ProjectionConfig;
use super::error::CameraError;
use super::motion::{MotionTest, PlanarFix};

/// The target as a unicycle: heading, and the inputs (v_t, ω_t).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projected {
    /// Filtered unwrapped θ_t, rad.
    pub theta_rad: f64,
    /// v_t = |v_xy|, m/s.
    pub v_mps: f64,
    /// ω_t, discrete derivative of the filtered θ_t, rad/s.
    pub omega_radps: f64,
    /// False until the planar speed has exceeded ε_v once.
    pub heading_valid: bool,
}

#[derive(Debug, Clone, Copy)]
struct Last {
    t_s: f64,
    raw_rad: f64,
    out: Projected,
}

/// Projection 3.2.10 with the hold 3.2.13, unwrapping, low-pass and derivative.
#[derive(Debug, Clone)]
pub struct Projection {
    speed_hold_mps: f64,
    motion: MotionTest,
    max_gap_s: f64,
    period_s: f64,
    filter: Butterworth2,
    last: Option<Last>,
}

impl Projection {
    /// `sample_rate_hz` is the camera rate the filter is designed for.
    pub fn new(cfg: &ProjectionConfig, sample_rate_hz: f64) -> Result<Self, CameraError> {
        cfg.validate()?;
        Ok(Self {
            speed_hold_mps: cfg.speed_hold_mps,
            motion: MotionTest::new(cfg.heading_chi2),
            max_gap_s: cfg.max_gap_s,
            period_s: 1.0 / sample_rate_hz,
            filter: Butterworth2::new(cfg.cutoff_hz, sample_rate_hz)?,
            last: None,
        })
    }

    /// Forgets the heading and the filter state.
    pub fn reset(&mut self) {
        self.last = None;
        self.motion.reset();
    }

    /// One estimate of the planar velocity at `t_s`. Times must not decrease; a repeated time
    /// returns the previous output.
    pub fn update(&mut self, t_s: f64, vx_mps: f64, vy_mps: f64) -> Result<Projected, CameraError> {
        self.update_at(t_s, vx_mps, vy_mps, None)
    }

    /// [`Self::update`] with the position estimate, for the motion test of `heading_chi2`
    /// ([`super::motion`]); without one the test is skipped.
    pub fn update_at(
        &mut self,
        t_s: f64,
        vx_mps: f64,
        vy_mps: f64,
        fix: Option<PlanarFix>,
    ) -> Result<Projected, CameraError> {
        if !(t_s.is_finite() && vx_mps.is_finite() && vy_mps.is_finite()) {
            return Err(CameraError::NonFinite {
                what: "projection input",
            });
        }
        let v = vx_mps.hypot(vy_mps);
        let fast = v > self.speed_hold_mps;
        let (moving, set_off) = match fix {
            Some(f) => {
                let moving = self.motion.heading_from(t_s, f, fast);
                (moving, self.motion.set_off())
            }
            None => (fast, false),
        };
        let heading = vy_mps.atan2(vx_mps);
        let Some(last) = self.last else {
            let out = if moving {
                self.filter.reset(heading);
                Projected {
                    theta_rad: heading,
                    v_mps: v,
                    omega_radps: 0.0,
                    heading_valid: true,
                }
            } else {
                Projected {
                    theta_rad: 0.0,
                    v_mps: v,
                    omega_radps: 0.0,
                    heading_valid: false,
                }
            };
            if moving {
                self.last = Some(Last {
                    t_s,
                    raw_rad: heading,
                    out,
                });
            }
            return Ok(out);
        };
        let dt = t_s - last.t_s;
        if dt < 0.0 {
            return Err(CameraError::TimeWentBack {
                last_s: last.t_s,
                t_s,
            });
        }
        if dt == 0.0 {
            return Ok(last.out);
        }
        let raw = if moving {
            unwrap_near(last.raw_rad, heading)
        } else {
            last.raw_rad
        };
        let out = if dt > self.max_gap_s || set_off {
            self.filter.reset(raw);
            Projected {
                theta_rad: raw,
                v_mps: v,
                omega_radps: 0.0,
                heading_valid: true,
            }
        } else {
            let n = ((dt / self.period_s).round() as usize).max(1);
            let mut theta = last.out.theta_rad;
            for i in 1..=n {
                let s = i as f64 / n as f64;
                theta = self.filter.step(last.raw_rad + (raw - last.raw_rad) * s);
            }
            Projected {
                theta_rad: theta,
                v_mps: v,
                omega_radps: (theta - last.out.theta_rad) / dt,
                heading_valid: true,
            }
        };
        self.last = Some(Last {
            t_s,
            raw_rad: raw,
            out,
        });
        Ok(out)
    }
}
