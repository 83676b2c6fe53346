//! What the two camera filters share: a stamped state and covariance, the counts of accepted
//! and rejected measurements, the first-measurement start and the Joseph-form update of a
//! measurement of the first three states (`H = [I₃ 0]`: position for the UAV, pose for the
//! UGV). Each filter brings its [`Motion`].

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::error::{CameraError, check_measurement};

/// A filter's model: how it starts, predicts and compares a measurement.
pub(crate) trait Motion<const N: usize> {
    /// Names of the measurement and its covariance in errors.
    const WHAT: (&'static str, &'static str);

    /// The state the first measurement `z` starts from.
    fn start(&self, z: &Vector3<f64>) -> SVector<f64, N>;

    /// Initial variances; the first three are replaced by the measurement's `R`.
    fn initial_var(&self) -> SVector<f64, N>;

    /// `(x, P)` predicted over `dt_s ≥ 0`.
    fn predict(
        &self,
        x: &SVector<f64, N>,
        p: &SMatrix<f64, N, N>,
        dt_s: f64,
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>);

    /// `z − H x⁻`, with whatever wrapping the measurement needs.
    fn innovation(&self, z: &Vector3<f64>, xp: &SVector<f64, N>) -> Vector3<f64> {
        z - xp.fixed_rows::<3>(0)
    }
}

/// A filter: its model, state and measurement counts.
#[derive(Debug, Clone)]
pub(crate) struct Track<M, const N: usize> {
    pub model: M,
    /// (time of the last update \[s\], state, covariance).
    pub state: Option<(f64, SVector<f64, N>, SMatrix<f64, N, N>)>,
    pub updates: u64,
    pub rejected: u64,
}

impl<M: Motion<N>, const N: usize> Track<M, N> {
    pub fn new(model: M) -> Self {
        Self {
            model,
            state: None,
            updates: 0,
            rejected: 0,
        }
    }

    /// Predicts to `t_s` and fuses `z` with covariance `r`: the first measurement starts the
    /// track with `P = diag(R, initial_var…)`. On error (non-finite input, time before the
    /// last update, covariance not positive definite) the track is unchanged and the
    /// rejection is counted.
    pub fn update(
        &mut self,
        t_s: f64,
        z: &Vector3<f64>,
        r: &Matrix3<f64>,
    ) -> Result<(), CameraError> {
        let res = self.try_update(t_s, z, r);
        match res {
            Ok(()) => self.updates += 1,
            Err(_) => self.rejected += 1,
        }
        res
    }

    fn try_update(
        &mut self,
        t_s: f64,
        z: &Vector3<f64>,
        r: &Matrix3<f64>,
    ) -> Result<(), CameraError> {
        check_measurement(t_s, z, r, M::WHAT.0, M::WHAT.1)?;
        let Some((last_s, x, p)) = self.state else {
            if r.cholesky().is_none() {
                return Err(CameraError::NotPositiveDefinite);
            }
            let mut p0 = SMatrix::<f64, N, N>::from_diagonal(&self.model.initial_var());
            p0.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
            self.state = Some((t_s, self.model.start(z), p0));
            return Ok(());
        };
        let (xp, pp) = self.predicted(last_s, &x, &p, t_s)?;
        let nu = self.model.innovation(z, &xp);
        let (x1, p1) = joseph_update(&xp, &pp, &nu, r)?;
        self.state = Some((t_s, x1, p1));
        Ok(())
    }

    fn predicted(
        &self,
        last_s: f64,
        x: &SVector<f64, N>,
        p: &SMatrix<f64, N, N>,
        t_s: f64,
    ) -> Result<(SVector<f64, N>, SMatrix<f64, N, N>), CameraError> {
        let dt = t_s - last_s;
        if dt < 0.0 {
            return Err(CameraError::TimeWentBack { last_s, t_s });
        }
        Ok(self.model.predict(x, p, dt))
    }

    /// State and covariance extrapolated to `t_s` without changing the filter; `None` before
    /// the first measurement or for a time before the last update.
    pub fn predict_to(&self, t_s: f64) -> Option<(SVector<f64, N>, SMatrix<f64, N, N>)> {
        let (last_s, x, p) = self.state.as_ref()?;
        self.predicted(*last_s, x, p, t_s).ok()
    }

    /// Time of the last update \[s\].
    pub fn stamp_s(&self) -> Option<f64> {
        self.state.map(|s| s.0)
    }

    /// The state (zero before the first measurement).
    pub fn x(&self) -> SVector<f64, N> {
        self.state.map_or(SVector::zeros(), |s| s.1)
    }

    /// The covariance (zero before the first measurement).
    pub fn p(&self) -> SMatrix<f64, N, N> {
        self.state.map_or(SMatrix::zeros(), |s| s.2)
    }
}

/// The Kalman update for `H = [I₃ 0]` in Joseph form (keeps `P` symmetric positive definite).
fn joseph_update<const N: usize>(
    xp: &SVector<f64, N>,
    pp: &SMatrix<f64, N, N>,
    nu: &Vector3<f64>,
    r: &Matrix3<f64>,
) -> Result<(SVector<f64, N>, SMatrix<f64, N, N>), CameraError> {
    let mut h = SMatrix::<f64, 3, N>::zeros();
    h.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
    let s = h * pp * h.transpose() + r;
    let s_chol = s.cholesky().ok_or(CameraError::NotPositiveDefinite)?;
    // K = P Hᵀ S⁻¹, computed as (S⁻¹ H P)ᵀ since S and P are symmetric.
    let k = s_chol.solve(&(h * pp)).transpose();
    let x1 = xp + k * nu;
    let i_kh = SMatrix::<f64, N, N>::identity() - k * h;
    let p1 = i_kh * pp * i_kh.transpose() + k * r * k.transpose();
    Ok((x1, (p1 + p1.transpose()) * 0.5))
}
