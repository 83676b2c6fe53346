//! Configuration of the camera pipeline (serde, unknown fields rejected, every field defaulted).
//!
//! The thesis gives no camera figures (chapter 4 only says a fixed camera sees the whole scene
//! and an AprilTag detector plus an EKF give poses and velocities), so the noise and filter
//! defaults below are assumptions, chosen for a tag seen from ~10 m and stated where defined.
//! Dropout and latency default to 0, matching assumptions 3 and 4 of 5.1 (measures arrive
//! continuously, no latency).

use atoc_control::check::{InvalidValue, all_finite, non_negative, positive};
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::error::CameraError;
use super::frames::isometry_from_rpy;
use super::imaging::{CameraKind, RenderedConfig};

/// Everything the camera estimator needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// `model` (default: the noise model on the true poses, [`DetectorConfig`]) or `rendered`
    /// (frames drawn from the true poses and AprilTag detection, [`RenderedConfig`]).
    pub kind: CameraKind,
    /// Frame rate, Hz. Default 30 (a common camera rate). It sets the
    /// Butterworth sample period; [`super::CameraEstimator::observe`] is called once per frame.
    pub rate_hz: f64,
    /// Pose of the camera in the world frame.
    pub world_from_camera: CameraPose,
    /// The simulated tag detector: noise, dropouts, latency.
    pub detector: DetectorConfig,
    /// The UAV's 3-D constant-velocity Kalman filter.
    pub uav_filter: UavFilterConfig,
    /// The UGVs' unicycle EKF.
    pub ugv_filter: UgvFilterConfig,
    /// The quadrotor projection 3.2.10–3.2.13.
    pub projection: ProjectionConfig,
    /// The rendered camera's sensor, scene and detector (used when `kind = "rendered"`; its
    /// latency is `detector.latency_s`, and `detector`'s noise figures stay the filters'
    /// measurement covariance).
    pub rendered: RenderedConfig,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            kind: CameraKind::Model,
            rendered: RenderedConfig::default(),
            rate_hz: 30.0,
            world_from_camera: CameraPose::default(),
            detector: DetectorConfig::default(),
            uav_filter: UavFilterConfig::default(),
            ugv_filter: UgvFilterConfig::default(),
            projection: ProjectionConfig::default(),
        }
    }
}

/// A rigid pose: position and roll-pitch-yaw (`R = Rz(yaw)·Ry(pitch)·Rx(roll)`). The camera
/// frame is the optical one: x right, y down in the image, z along the optical axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraPose {
    /// Camera centre in the world frame, m. Default `[2, −3.5, 7.5]`: on a mast at the side of
    /// the arena, like Fig. 4.1 (the thesis scenario flies over x ∈ [0, 4.7], y ∈ [0, 3.1] m).
    pub position_m: [f64; 3],
    /// Orientation of the camera frame in the world frame, rad. Default
    /// `[atan2(5, 7.5) − π, 0, 0]`: the optical axis through `(2, 1.5, 0)`, 56° below the
    /// horizon, image x along world x. Looking down at a slant rather than straight down keeps
    /// the quadrotor, 1 m above the robot, from hiding the robot's tag; with the default
    /// intrinsics the floor is seen over x ∈ [−2, 6], y ∈ [−2, 8] m.
    pub rpy_rad: [f64; 3],
}

impl Default for CameraPose {
    fn default() -> Self {
        Self {
            position_m: [2.0, -3.5, 7.5],
            rpy_rad: [-2.5535900500422257, 0.0, 0.0],
        }
    }
}

impl CameraPose {
    /// The pose as an isometry `world_from_camera` (maps camera coordinates to world ones).
    pub fn isometry(&self) -> Isometry3<f64> {
        isometry_from_rpy(self.position_m, self.rpy_rad)
    }
}

/// The simulated AprilTag detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// Standard deviation of the tag position error along the camera axes (x, y lateral, z
    /// depth), m. Default `[0.01, 0.01, 0.03]`: tag pose estimates are ~3× worse in depth.
    pub position_std_m: [f64; 3],
    /// Standard deviation of each component of the tag orientation error (a rotation vector
    /// in the tag frame), rad. Default 0.01 (≈ 0.6°).
    pub orientation_std_rad: f64,
    /// Probability that a tag is not detected in a frame, in [0, 1]. Default 0 (5.1, assumption 3).
    pub dropout_probability: f64,
    /// Time from taking a frame to its measurement being available, s. Default 0 (5.1,
    /// assumption 4).
    pub latency_s: f64,
    /// If set, the position noise grows with the tag's distance `d` from the camera as a pinhole
    /// makes it: the lateral standard deviations scale with `d/d_ref`, the depth one with
    /// `(d/d_ref)²`, and `position_std_m` is their value at `d_ref`, m. Default none (constant).
    /// The shipped calibration of the rendered camera sets it (docs/camera.md).
    pub reference_distance_m: Option<f64>,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            position_std_m: [0.01, 0.01, 0.03],
            orientation_std_rad: 0.01,
            dropout_probability: 0.0,
            latency_s: 0.0,
            reference_distance_m: None,
        }
    }
}

/// The UAV filter: state `[p, v]` in 3-D, constant velocity driven by white acceleration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UavFilterConfig {
    /// Power spectral density of the white acceleration, per axis, m²/s³. Default 0.1: with
    /// the default detector noise this gives ~0.05 m/s velocity noise per axis and ~0.1 s lag
    /// (a turn at 0.5 m/s² is followed with a few cm/s of error); 1.0 quadruples the noise.
    pub accel_psd_m2_s3: f64,
    /// Standard deviation of the initial velocity (the first fix gives position only), m/s.
    /// Default 2.
    pub initial_velocity_std_mps: f64,
    /// Floor added (in quadrature) to the measurement standard deviation, m, so a noise-free
    /// detector still gives a well-conditioned filter. Default 1e-3.
    pub min_position_std_m: f64,
}

impl Default for UavFilterConfig {
    fn default() -> Self {
        Self {
            accel_psd_m2_s3: 0.1,
            initial_velocity_std_mps: 2.0,
            min_position_std_m: 1e-3,
        }
    }
}

/// The UGV filter: a unicycle (3.1.1) with state `[x, y, θ, v, ω]`, (v, ω) driven by white
/// accelerations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UgvFilterConfig {
    /// PSD of the white linear acceleration, m²/s³. Default 0.1, as the UAV's: with the
    /// default noise, speed noise ≈ 0.05 m/s.
    pub accel_psd_m2_s3: f64,
    /// PSD of the white angular acceleration, rad²/s³. Default 0.3.
    pub yaw_accel_psd_rad2_s3: f64,
    /// PSD of an isotropic position random walk, m²/s: absorbs what the unicycle does not
    /// model (wheel slip, the tag not on the axle centre). Default 1e-4.
    pub position_psd_m2_s: f64,
    /// Standard deviation of the initial speed, m/s. Default 1.
    pub initial_speed_std_mps: f64,
    /// Standard deviation of the initial yaw rate, rad/s. Default 1.
    pub initial_yaw_rate_std_radps: f64,
    /// Floor added in quadrature to the position measurement std, m. Default 1e-3.
    pub min_position_std_m: f64,
    /// Floor added in quadrature to the yaw measurement std, rad. Default 1e-3.
    pub min_yaw_std_rad: f64,
}

impl Default for UgvFilterConfig {
    fn default() -> Self {
        Self {
            accel_psd_m2_s3: 0.1,
            yaw_accel_psd_rad2_s3: 0.3,
            position_psd_m2_s: 1e-4,
            initial_speed_std_mps: 1.0,
            initial_yaw_rate_std_radps: 1.0,
            min_position_std_m: 1e-3,
            min_yaw_std_rad: 1e-3,
        }
    }
}

/// The quadrotor projection onto the unicycle space (3.2.10), with the hold of 3.2.13, a
/// Butterworth low-pass on the unwrapped θ_t and a discrete derivative for ω_t.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProjectionConfig {
    /// ε_v of 3.2.13, m/s: below this planar speed θ_t keeps its previous value. Default 0.2:
    /// ~4σ of the planar velocity noise of the default UAV filter at hover, so a hovering
    /// target holds its heading instead of following noise.
    pub speed_hold_mps: f64,
    /// Cut-off of the 2nd-order Butterworth on θ_t, Hz; below half the frame rate.
    /// Default 1: with the default noise ω_t has ~0.1 rad/s noise at 1 m/s (it grows as 1/v
    /// and roughly as f_c^1.5); the price is a lag of θ_t of ~0.22 s (the filter's DC group
    /// delay) plus the UAV filter's.
    pub cutoff_hz: f64,
    /// A gap between estimates longer than this restarts the filter at the new heading, s.
    /// Default 0.5.
    pub max_gap_s: f64,
    /// UAV filter updates needed before a target estimate is flagged valid. Default 3.
    pub min_updates: u32,
    /// The motion test (`camera::motion`): a stopped target takes up a heading of motion only
    /// once its position estimate has left where it stopped at this χ² quantile (2 degrees of
    /// freedom; 9.21 is the 99 % one). Default 0: off, the thesis's 3.2.13 alone. It keeps a
    /// hovering target's heading still and delays the heading of a slow start
    /// (docs/scenarios.md, "Noise at hover: the motion test").
    pub heading_chi2: f64,
}

impl Default for ProjectionConfig {
    fn default() -> Self {
        Self {
            speed_hold_mps: 0.2,
            cutoff_hz: 1.0,
            max_gap_s: 0.5,
            min_updates: 3,
            heading_chi2: 0.0,
        }
    }
}

/// A range check the shared validators do not cover.
fn require(ok: bool, field: &str, value: f64, expected: &'static str) -> Result<(), InvalidValue> {
    if ok {
        Ok(())
    } else {
        Err(InvalidValue {
            field: field.to_string(),
            value,
            expected,
        })
    }
}

impl DetectorConfig {
    pub fn validate(&self) -> Result<(), CameraError> {
        for s in self.position_std_m {
            non_negative("detector.position_std_m", s)?;
        }
        non_negative("detector.orientation_std_rad", self.orientation_std_rad)?;
        let p = self.dropout_probability;
        require(
            (0.0..=1.0).contains(&p),
            "detector.dropout_probability",
            p,
            "in [0, 1]",
        )?;
        require(
            self.latency_s.is_finite() && (0.0..1e6).contains(&self.latency_s),
            "detector.latency_s",
            self.latency_s,
            "in [0, 1e6) s",
        )?;
        if let Some(d) = self.reference_distance_m {
            positive("detector.reference_distance_m", d)?;
        }
        Ok(())
    }
}

impl UavFilterConfig {
    pub fn validate(&self) -> Result<(), CameraError> {
        positive("uav_filter.accel_psd_m2_s3", self.accel_psd_m2_s3)?;
        positive(
            "uav_filter.initial_velocity_std_mps",
            self.initial_velocity_std_mps,
        )?;
        positive("uav_filter.min_position_std_m", self.min_position_std_m)?;
        Ok(())
    }
}

impl UgvFilterConfig {
    pub fn validate(&self) -> Result<(), CameraError> {
        positive("ugv_filter.accel_psd_m2_s3", self.accel_psd_m2_s3)?;
        positive(
            "ugv_filter.yaw_accel_psd_rad2_s3",
            self.yaw_accel_psd_rad2_s3,
        )?;
        non_negative("ugv_filter.position_psd_m2_s", self.position_psd_m2_s)?;
        positive(
            "ugv_filter.initial_speed_std_mps",
            self.initial_speed_std_mps,
        )?;
        positive(
            "ugv_filter.initial_yaw_rate_std_radps",
            self.initial_yaw_rate_std_radps,
        )?;
        positive("ugv_filter.min_position_std_m", self.min_position_std_m)?;
        positive("ugv_filter.min_yaw_std_rad", self.min_yaw_std_rad)?;
        Ok(())
    }
}

impl ProjectionConfig {
    /// Checks the fields; the cut-off is checked against the frame rate by the Butterworth.
    pub fn validate(&self) -> Result<(), CameraError> {
        non_negative("projection.speed_hold_mps", self.speed_hold_mps)?;
        positive("projection.cutoff_hz", self.cutoff_hz)?;
        positive("projection.max_gap_s", self.max_gap_s)?;
        non_negative("projection.heading_chi2", self.heading_chi2)?;
        Ok(())
    }
}

impl CameraConfig {
    /// Checks every field (ranges, finiteness, cut-off below Nyquist).
    pub fn validate(&self) -> Result<(), CameraError> {
        positive("rate_hz", self.rate_hz)?;
        let pose = &self.world_from_camera;
        all_finite("world_from_camera.position_m", &pose.position_m)?;
        all_finite("world_from_camera.rpy_rad", &pose.rpy_rad)?;
        self.detector.validate()?;
        self.uav_filter.validate()?;
        self.ugv_filter.validate()?;
        self.projection.validate()?;
        self.rendered.validate()?;
        require(
            self.projection.cutoff_hz < 0.5 * self.rate_hz,
            "projection.cutoff_hz",
            self.projection.cutoff_hz,
            "below half the frame rate",
        )?;
        Ok(())
    }
}
