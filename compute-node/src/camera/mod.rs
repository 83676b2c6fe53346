//! Camera estimation of the compute node (thesis chapter 4, 3.2.1).
//!
//! A fixed camera (pose `world_from_camera`) sees the whole scene. Each frame:
//!
//! 1. [`detector`]: each vehicle's tag pose in the camera frame, `T_CT = T_WC⁻¹·T_WT`, with
//!    Gaussian position/orientation noise, random dropouts and a fixed latency, as an
//!    AprilTag detector would give it; converted back, `T̃_WT = T_WC·T̃_CT`.
//! 2. [`uav_ekf`]: the target's 3-D constant-velocity Kalman filter → `p`, `v`.
//! 3. [`ugv_ekf`]: each agent's unicycle EKF → `x, y, θ` (unwrapped), `v`, `ω`, `v_x, v_y`.
//! 4. [`projection`]: the target as a unicycle, 3.2.10 with the hold 3.2.13, unwrapping, a
//!    2nd-order [`butterworth`] low-pass on θ_t and a discrete derivative for ω_t.
//!
//! With `kind = "rendered"` step 1 is real: [`render`] draws the frame from the true poses and
//! [`tag_detection`] runs AprilTag 3 on it ([`rendered`]); see docs/camera.md.
//!
//! [`CameraEstimator`] strings these together; each piece is usable and tested on its own.
//! No I/O and no clock: frame times are arguments.

pub mod butterworth;
pub mod calibration;
pub mod config;
pub mod detector;
pub mod error;
pub mod estimator;
pub mod frames;
pub mod imaging;
pub mod motion;
pub mod projection;
pub mod render;
pub mod rendered;
pub mod tag_detection;
pub mod tag_pattern;
mod track;
pub mod tracking;
pub mod uav_ekf;
pub mod ugv_ekf;

pub use butterworth::Butterworth2;
pub use config::{
    CameraConfig, CameraPose, DetectorConfig, ProjectionConfig, UavFilterConfig, UgvFilterConfig,
};
pub use detector::{DetectOutcome, Detection, Subject, TagDetector};
pub use error::CameraError;
pub use estimator::{
    AgentEstimate, CameraEstimator, CameraOutput, CameraStats, UavEstimate, UavTruth, UgvTruth,
};
pub use imaging::{CameraKind, Intrinsics, RenderedConfig};
pub use motion::{MotionTest, PlanarFix, STOP_AFTER_S};
pub use projection::{Projected, Projection};
pub use render::{GrayImage, Rect, Renderer, TagInstance};
pub use rendered::{RenderedCamera, SceneTag};
pub use tag_detection::{FrameDetections, Refusal, TagObservation, TagPoseDetector};
pub use tracking::{TagTracker, TrackingConfig};
pub use uav_ekf::UavEkf;
pub use ugv_ekf::UgvEkf;
