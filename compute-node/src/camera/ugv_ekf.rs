//! The UGV filter: an EKF on the unicycle (3.1.1), the DDR's kinematics, which ties the
//! velocity direction to the heading (a DDR cannot move sideways).
//!
//! State `x = [x, y, θ, v, ω]`, θ unwrapped (continuous). Prediction over `T` assumes constant
//! (v, ω), whose exact solution is, with `φ = θ + ωT/2` and `c = sinc(ωT/2)`,
//!
//! ```text
//! x⁺ = x + vT·c·cos φ     y⁺ = y + vT·c·sin φ     θ⁺ = θ + ωT
//! ```
//!
//! (the same circle as `atoc_control::unicycle::exact_motion`, written without the `v/ω`
//! that cancels badly for small ω). Its Jacobian, with `c' = sinc'(ωT/2)`:
//!
//! ```text
//! ∂x⁺/∂θ = −vT·c·sin φ   ∂x⁺/∂v = T·c·cos φ   ∂x⁺/∂ω = vT²/2·(c'·cos φ − c·sin φ)
//! ∂y⁺/∂θ =  vT·c·cos φ   ∂y⁺/∂v = T·c·sin φ   ∂y⁺/∂ω = vT²/2·(c'·sin φ + c·cos φ)
//! ```
//!
//! Process noise: white accelerations on v (PSD `q_v`) and ω (PSD `q_ω`), discretised as in
//! a constant-velocity model along the heading `h = [cos φ, sin φ]`, plus an isotropic position
//! random walk `q_p` for what the unicycle does not model:
//!
//! ```text
//! Q_pp = q_v·T³/3·h·hᵀ + q_p·T·I   Q_pv = q_v·T²/2·h   Q_vv = q_v·T
//! Q_θθ = q_ω·T³/3                  Q_θω = q_ω·T²/2     Q_ωω = q_ω·T
//! ```
//!
//! Measurement `z = [x, y, θ_wrapped]`, `H = [I₃ 0]`, innovation `[z_x − x, z_y − y,
//! wrap(z_θ − θ)]`: the tag yaw lives in (−π, π], the state's θ keeps counting turns.
//! Output velocity `[v_x, v_y] = v·[cos θ, sin θ]`. First measurement: `[x, y, θ] = z`,
//! `v = ω = 0`, `P = diag(R, σ_v0², σ_ω0²)`. Joseph-form update.

use atoc_control::angle::wrap_pi;
use nalgebra::{Matrix3, Matrix5, Vector2, Vector3, Vector5};

use super::config::UgvFilterConfig;
use super::error::CameraError;
use super::track::{Motion, Track};

/// `sinc(u) = sin(u)/u` and its derivative, with series near 0.
#[inline]
fn sinc_and_derivative(u: f64) -> (f64, f64) {
    if u.abs() < 1e-4 {
        let u2 = u * u;
        (1.0 - u2 / 6.0, -u / 3.0 + u * u2 / 30.0)
    } else {
        let (s, c) = u.sin_cos();
        (s / u, (u * c - s) / (u * u))
    }
}

/// The unicycle under constant (v, ω) for `dt_s`: the state after the step and its Jacobian.
pub fn unicycle_transition(x: &Vector5<f64>, dt_s: f64) -> (Vector5<f64>, Matrix5<f64>) {
    let (th, v, w) = (x[2], x[3], x[4]);
    let t = dt_s;
    let (c, dc) = sinc_and_derivative(w * t / 2.0);
    let (sp, cp) = (th + w * t / 2.0).sin_cos();
    let next = Vector5::new(
        x[0] + v * t * c * cp,
        x[1] + v * t * c * sp,
        th + w * t,
        v,
        w,
    );
    let mut f = Matrix5::identity();
    f[(0, 2)] = -v * t * c * sp;
    f[(0, 3)] = t * c * cp;
    f[(0, 4)] = v * t * t / 2.0 * (dc * cp - c * sp);
    f[(1, 2)] = v * t * c * cp;
    f[(1, 3)] = t * c * sp;
    f[(1, 4)] = v * t * t / 2.0 * (dc * sp + c * cp);
    f[(2, 4)] = t;
    (next, f)
}

/// Unicycle EKF for one UGV.
#[derive(Debug, Clone)]
pub struct UgvEkf {
    track: Track<Unicycle, 5>,
}

/// The model of the module docs.
#[derive(Debug, Clone)]
struct Unicycle {
    q_v: f64,
    q_w: f64,
    q_p: f64,
    initial_speed_var: f64,
    initial_yaw_rate_var: f64,
}

impl Unicycle {
    fn process_noise(&self, phi_rad: f64, dt_s: f64) -> Matrix5<f64> {
        let t = dt_s;
        let (s, c) = phi_rad.sin_cos();
        let hv = Vector2::new(c, s);
        let mut q = Matrix5::zeros();
        let pp = hv * hv.transpose() * (self.q_v * t * t * t / 3.0)
            + nalgebra::Matrix2::identity() * (self.q_p * t);
        q.fixed_view_mut::<2, 2>(0, 0).copy_from(&pp);
        for i in 0..2 {
            q[(i, 3)] = self.q_v * t * t / 2.0 * hv[i];
            q[(3, i)] = q[(i, 3)];
        }
        q[(3, 3)] = self.q_v * t;
        q[(2, 2)] = self.q_w * t * t * t / 3.0;
        q[(2, 4)] = self.q_w * t * t / 2.0;
        q[(4, 2)] = q[(2, 4)];
        q[(4, 4)] = self.q_w * t;
        q
    }
}

impl Motion<5> for Unicycle {
    const WHAT: (&'static str, &'static str) =
        ("UGV pose measurement", "UGV measurement covariance");

    fn start(&self, z: &Vector3<f64>) -> Vector5<f64> {
        Vector5::new(z[0], z[1], wrap_pi(z[2]), 0.0, 0.0)
    }

    fn initial_var(&self) -> Vector5<f64> {
        Vector5::new(
            0.0,
            0.0,
            0.0,
            self.initial_speed_var,
            self.initial_yaw_rate_var,
        )
    }

    fn predict(
        &self,
        x: &Vector5<f64>,
        p: &Matrix5<f64>,
        dt_s: f64,
    ) -> (Vector5<f64>, Matrix5<f64>) {
        let (xn, f) = unicycle_transition(x, dt_s);
        let q = self.process_noise(x[2] + x[4] * dt_s / 2.0, dt_s);
        (xn, f * p * f.transpose() + q)
    }

    /// The tag yaw lives in (−π, π], the state's θ keeps counting turns.
    fn innovation(&self, z: &Vector3<f64>, xp: &Vector5<f64>) -> Vector3<f64> {
        Vector3::new(z[0] - xp[0], z[1] - xp[1], wrap_pi(z[2] - xp[2]))
    }
}

impl UgvEkf {
    pub fn new(cfg: &UgvFilterConfig) -> Result<Self, CameraError> {
        cfg.validate()?;
        Ok(Self {
            track: Track::new(Unicycle {
                q_v: cfg.accel_psd_m2_s3,
                q_w: cfg.yaw_accel_psd_rad2_s3,
                q_p: cfg.position_psd_m2_s,
                initial_speed_var: cfg.initial_speed_std_mps.powi(2),
                initial_yaw_rate_var: cfg.initial_yaw_rate_std_radps.powi(2),
            }),
        })
    }

    /// Process noise of the module docs for a step `dt_s` at mid-step heading `phi_rad`.
    pub fn process_noise(&self, phi_rad: f64, dt_s: f64) -> Matrix5<f64> {
        self.track.model.process_noise(phi_rad, dt_s)
    }

    /// Predicts to `t_s` and fuses `z = [x, y, yaw]` (yaw in any 2π branch) with covariance
    /// `r`. On error the filter is unchanged and the rejection is counted.
    pub fn update(
        &mut self,
        t_s: f64,
        z: &Vector3<f64>,
        r: &Matrix3<f64>,
    ) -> Result<(), CameraError> {
        self.track.update(t_s, z, r)
    }

    /// State and covariance extrapolated to `t_s` without changing the filter.
    pub fn predict_to(&self, t_s: f64) -> Option<(Vector5<f64>, Matrix5<f64>)> {
        self.track.predict_to(t_s)
    }

    pub fn is_initialized(&self) -> bool {
        self.track.state.is_some()
    }

    /// Time of the last update, s.
    pub fn stamp_s(&self) -> Option<f64> {
        self.track.stamp_s()
    }

    /// `[x, y, θ, v, ω]` (zero before the first measurement); θ unwrapped.
    pub fn state(&self) -> Vector5<f64> {
        self.track.x()
    }

    /// Planar velocity `v·[cos θ, sin θ]`, m/s.
    pub fn velocity_xy(&self) -> Vector2<f64> {
        let x = self.state();
        Vector2::new(x[3] * x[2].cos(), x[3] * x[2].sin())
    }

    pub fn covariance(&self) -> Matrix5<f64> {
        self.track.p()
    }

    pub fn updates(&self) -> u64 {
        self.track.updates
    }

    pub fn rejected(&self) -> u64 {
        self.track.rejected
    }
}
