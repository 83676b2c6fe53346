//! Errors of the camera estimation pieces.

use atoc_control::check::InvalidValue;
use thiserror::Error;

/// What can go wrong in the camera pipeline: bad configuration, non-finite input, time that
/// runs backwards, or a covariance that lost positive definiteness. Filters return these and
/// leave their state untouched.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CameraError {
    #[error("invalid configuration: {0}")]
    InvalidConfig(#[from] InvalidValue),
    #[error("{what} is not finite")]
    NonFinite { what: &'static str },
    #[error("time went back: {t_s} s is before the last update at {last_s} s")]
    TimeWentBack { last_s: f64, t_s: f64 },
    #[error("innovation covariance is not positive definite")]
    NotPositiveDefinite,
    /// The AprilTag detector could not be set up or was given a frame of the wrong size.
    #[error("tag detector: {0}")]
    Detector(String),
}

/// The entry check both filters run before touching their state: a finite time, measurement
/// and measurement covariance; `what_z` and `what_r` name the last two in the error.
pub(crate) fn check_measurement<const N: usize>(
    t_s: f64,
    z: &nalgebra::SVector<f64, N>,
    r: &nalgebra::SMatrix<f64, N, N>,
    what_z: &'static str,
    what_r: &'static str,
) -> Result<(), CameraError> {
    if !t_s.is_finite() {
        return Err(CameraError::NonFinite { what: "time" });
    }
    if !z.iter().all(|v| v.is_finite()) {
        return Err(CameraError::NonFinite { what: what_z });
    }
    if !r.iter().all(|v| v.is_finite()) {
        return Err(CameraError::NonFinite { what: what_r });
    }
    Ok(())
}
