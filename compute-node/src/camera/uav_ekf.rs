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

use nalgebra::{Matrix3, Matrix3x6, Matrix6, Vector3, Vector6};

use super::config::UavFilterConfig;
use super::error::{CameraError, check_measurement};

/// 3-D constant-velocity Kalman filter (the "EKF" of chapter 4 for the target).
#[derive(Debug, Clone)]
pub struct UavEkf {
    accel_psd: f64,
    initial_velocity_var: f64,
    state: Option<(f64, Vector6<f64>, Matrix6<f64>)>,
    updates: u64,
    rejected: u64,
}

fn h() -> Matrix3x6<f64> {
    Matrix3x6::new(
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    )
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

impl UavEkf {
    pub fn new(cfg: &UavFilterConfig) -> Result<Self, CameraError> {
        cfg.validate()?;
        Ok(Self {
            accel_psd: cfg.accel_psd_m2_s3,
            initial_velocity_var: cfg.initial_velocity_std_mps.powi(2),
            state: None,
            updates: 0,
            rejected: 0,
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
        let res = self.try_update(t_s, z_m, r);
        if res.is_err() {
            self.rejected += 1;
        }
        res
    }

    fn try_update(
        &mut self,
        t_s: f64,
        z: &Vector3<f64>,
        r: &Matrix3<f64>,
    ) -> Result<(), CameraError> {
        check_measurement(
            t_s,
            z,
            r,
            "UAV position measurement",
            "UAV measurement covariance",
        )?;
        let Some((last_s, x, p)) = self.state else {
            if r.cholesky().is_none() {
                return Err(CameraError::NotPositiveDefinite);
            }
            let mut p0 = Matrix6::identity() * self.initial_velocity_var;
            p0.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
            let mut x0 = Vector6::zeros();
            x0.fixed_rows_mut::<3>(0).copy_from(z);
            self.state = Some((t_s, x0, p0));
            self.updates += 1;
            return Ok(());
        };
        let (xp, pp) = self.predicted(last_s, &x, &p, t_s)?;
        let h = h();
        let s = h * pp * h.transpose() + r;
        let s_chol = s.cholesky().ok_or(CameraError::NotPositiveDefinite)?;
        // K = P Hᵀ S⁻¹, computed as (S⁻¹ H P)ᵀ since S and P are symmetric.
        let k = s_chol.solve(&(h * pp)).transpose();
        let x1 = xp + k * (z - h * xp);
        let i_kh = Matrix6::identity() - k * h;
        let p1 = i_kh * pp * i_kh.transpose() + k * r * k.transpose();
        let p1 = (p1 + p1.transpose()) * 0.5;
        self.state = Some((t_s, x1, p1));
        self.updates += 1;
        Ok(())
    }

    fn predicted(
        &self,
        last_s: f64,
        x: &Vector6<f64>,
        p: &Matrix6<f64>,
        t_s: f64,
    ) -> Result<(Vector6<f64>, Matrix6<f64>), CameraError> {
        let dt = t_s - last_s;
        if dt < 0.0 {
            return Err(CameraError::TimeWentBack { last_s, t_s });
        }
        let (f, q) = transition(dt, self.accel_psd);
        Ok((f * x, f * p * f.transpose() + q))
    }

    /// The state `[p, v]` and covariance extrapolated to `t_s` (the filter is not changed);
    /// `None` before the first measurement or for a time before the last update.
    pub fn predict_to(&self, t_s: f64) -> Option<(Vector6<f64>, Matrix6<f64>)> {
        let (last_s, x, p) = self.state.as_ref()?;
        self.predicted(*last_s, x, p, t_s).ok()
    }

    pub fn is_initialized(&self) -> bool {
        self.state.is_some()
    }

    /// Time of the last update, s.
    pub fn stamp_s(&self) -> Option<f64> {
        self.state.map(|s| s.0)
    }

    /// Position estimate, m (zero before the first measurement).
    pub fn position(&self) -> Vector3<f64> {
        self.state
            .map_or(Vector3::zeros(), |s| s.1.fixed_rows::<3>(0).into_owned())
    }

    /// Velocity estimate, m/s (zero before the first measurement).
    pub fn velocity(&self) -> Vector3<f64> {
        self.state
            .map_or(Vector3::zeros(), |s| s.1.fixed_rows::<3>(3).into_owned())
    }

    /// State covariance (zero before the first measurement).
    pub fn covariance(&self) -> Matrix6<f64> {
        self.state.map_or(Matrix6::zeros(), |s| s.2)
    }

    /// Accepted measurements.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Rejected measurements (non-finite, out of order, ill-conditioned).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}
