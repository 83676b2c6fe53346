//! The UAV filter: a 3-D constant-velocity Kalman filter on world-frame tag positions.
//!
//! State `x = [p, v] ∈ ℝ⁶`, model `ṗ = v`, `v̇ = w` with `w` white of PSD `q` per axis
//! (the quadrotor's acceleration, unknown because its input is, 3.2.12). Over a step `T`:
//!
//! ```text
//! F = [I  T·I]      Q = q·[T³/3·I  T²/2·I]
//!     [0   I ]            [T²/2·I   T·I  ]
//! ```
//!
//! Measurement `z = p + n`, `n ~ N(0, R)` with `R` the detector's camera-frame position
//! covariance rotated into the world (`R_W = R_WC·R_C·R_WCᵀ`). The model is linear, so the EKF
//! is the Kalman filter itself; the update uses the Joseph form to keep `P` symmetric positive
//! definite. Constant velocity rather than constant acceleration: at 30 Hz a CA model turns
//! position noise into much noisier velocities, and the projection's low-pass follows anyway.
//! The first measurement initialises `p = z`, `v = 0`, `P = diag(R, σ_v0²·I)`.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use super::config::UavFilterConfig;
use super::error::CameraError;
use super::track::{Motion, Track};

/// 3-D constant-velocity Kalman filter (the "EKF" of chapter 4 for the target).
#[derive(Debug, Clone)]
pub struct UavEkf {
    track: Track<ConstantVelocity, 6>,
}

/// The model of the module docs.
#[derive(Debug, Clone)]
struct ConstantVelocity {
    accel_psd: f64,
    initial_velocity_var: f64,
}

/// `F(T)` and `Q(T)` of the module docs.
pub fn transition(dt_s: f64, accel_psd: f64) -> (Matrix6<f64>, Matrix6<f64>) {
    let mut f = Matrix6::identity();
    let mut q = Matrix6::zeros();
    let (t, t2, t3) = (dt_s, dt_s * dt_s, dt_s * dt_s * dt_s);
    for i in 0..3 {
        f[(i, i + 3)] = t;
        q[(i, i)] = accel_psd * t3 / 3.0;
        q[(i, i + 3)] = accel_psd * t2 / 2.0;
        q[(i + 3, i)] = accel_psd * t2 / 2.0;
        q[(i + 3, i + 3)] = accel_psd * t;
    }
    (f, q)
}

impl Motion<6> for ConstantVelocity {
    const WHAT: (&'static str, &'static str) =
        ("UAV position measurement", "UAV measurement covariance");

    fn start(&self, z: &Vector3<f64>) -> Vector6<f64> {
        Vector6::new(z[0], z[1], z[2], 0.0, 0.0, 0.0)
    }

    fn initial_var(&self) -> Vector6<f64> {
        Vector6::repeat(self.initial_velocity_var)
    }

    fn predict(
        &self,
        x: &Vector6<f64>,
        p: &Matrix6<f64>,
        dt_s: f64,
    ) -> (Vector6<f64>, Matrix6<f64>) {
        let (f, q) = transition(dt_s, self.accel_psd);
        (f * x, f * p * f.transpose() + q)
    }
}

impl UavEkf {
    pub fn new(cfg: &UavFilterConfig) -> Result<Self, CameraError> {
        cfg.validate()?;
        Ok(Self {
            track: Track::new(ConstantVelocity {
                accel_psd: cfg.accel_psd_m2_s3,
                initial_velocity_var: cfg.initial_velocity_std_mps.powi(2),
            }),
        })
    }

    /// Predicts to `t_s` and fuses the position `z_m` with covariance `r` (world frame).
    /// On error (non-finite input, time before the last update, covariance not positive
    /// definite) the filter is unchanged and the rejection is counted.
    pub fn update(
        &mut self,
        t_s: f64,
        z_m: &Vector3<f64>,
        r: &Matrix3<f64>,
    ) -> Result<(), CameraError> {
        self.track.update(t_s, z_m, r)
    }

    /// The state `[p, v]` and covariance extrapolated to `t_s` (the filter is not changed);
    /// `None` before the first measurement or for a time before the last update.
    pub fn predict_to(&self, t_s: f64) -> Option<(Vector6<f64>, Matrix6<f64>)> {
        self.track.predict_to(t_s)
    }

    pub fn is_initialized(&self) -> bool {
        self.track.state.is_some()
    }

    /// Time of the last update, s.
    pub fn stamp_s(&self) -> Option<f64> {
        self.track.stamp_s()
    }

    /// Position estimate, m (zero before the first measurement).
    pub fn position(&self) -> Vector3<f64> {
        self.track.x().fixed_rows::<3>(0).into_owned()
    }

    /// Velocity estimate, m/s (zero before the first measurement).
    pub fn velocity(&self) -> Vector3<f64> {
        self.track.x().fixed_rows::<3>(3).into_owned()
    }

    /// State covariance (zero before the first measurement).
    pub fn covariance(&self) -> Matrix6<f64> {
        self.track.p()
    }

    /// Accepted measurements.
    pub fn updates(&self) -> u64 {
        self.track.updates
    }

    /// Rejected measurements (non-finite, out of order, ill-conditioned).
    pub fn rejected(&self) -> u64 {
        self.track.rejected
    }
}
