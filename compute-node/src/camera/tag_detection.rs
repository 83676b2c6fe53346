//! Real tag detection: AprilTag 3 (the `apriltag` crate, whose `apriltag-sys` compiles the
//! library's C source shipped inside the crate) on a grey frame, then the library's pose
//! estimation (orthogonal iteration, both solutions of the planar ambiguity) with the tag size
//! and the intrinsics.
//!
//! AprilTag's tag frame has x right, y down (along the pattern's rows) and z into the tag; the
//! scene's tag frame ([`super::render::TagInstance`]) has y up and z out of the face, so
//! `R_CT = R_CA · diag(1, −1, −1)`.

use apriltag::{Detector, Family, Image, TagParams};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::error::CameraError;
use super::imaging::{AprilTagConfig, Intrinsics};
use super::render::{GrayImage, Rect};

/// One accepted tag: its id and pose in the camera frame (the scene's tag convention).
#[derive(Debug, Clone, PartialEq)]
pub struct TagObservation {
    pub tag_id: u32,
    pub camera_from_tag: Isometry3<f64>,
    /// Corners in the image, px (AprilTag's order).
    pub corners_px: [[f64; 2]; 4],
    pub decision_margin: f32,
    pub hamming: u32,
    /// Object-space error of the chosen pose and of the other solution (∞ if none).
    pub pose_error: f64,
    pub other_pose_error: f64,
}

/// Why a detection was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// `decision_margin` below the configured minimum.
    LowMargin,
    /// The pose estimation gave no solution or a non-finite one.
    PoseFailed,
    /// The two solutions of the planar ambiguity fit about as well.
    Ambiguous,
    /// The same id more than once in a frame: none of them is trusted.
    Duplicate,
}

/// What one frame gave.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameDetections {
    pub accepted: Vec<TagObservation>,
    pub refused: Vec<(u32, Refusal)>,
}

/// The AprilTag detector of one camera, with its image buffer.
pub struct TagPoseDetector {
    detector: Detector,
    image: Image,
    params: TagParams,
    cfg: AprilTagConfig,
    /// The world's up in the camera frame, if known ([`Self::with_up`]).
    up_c: Option<Vector3<f64>>,
}

// SAFETY: the C detector keeps no thread-local state and is used through `&mut self` only (its
// worker pool is created and joined inside each `detect`); the image is owned.
unsafe impl Send for TagPoseDetector {}

/// Flips the scene's tag frame to AprilTag's (and back: it is its own inverse).
fn flip() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
}

impl TagPoseDetector {
    pub fn new(
        cfg: &AprilTagConfig,
        intr: &Intrinsics,
        tag_size_m: f64,
    ) -> Result<Self, CameraError> {
        cfg.validate()?;
        intr.validate()?;
        let mut detector = Detector::builder()
            .add_family_bits(Family::tag_36h11(), cfg.max_hamming as usize)
            .build()
            .map_err(|e| CameraError::Detector(e.to_string()))?;
        detector.set_decimation(cfg.decimate);
        detector.set_sigma(cfg.sigma_px);
        detector.set_thread_number(cfg.threads);
        detector.set_refine_edges(true);
        let (w, h) = (intr.width_px as usize, intr.height_px as usize);
        let image =
            Image::zeros_with_stride(w, h, w).map_err(|e| CameraError::Detector(e.to_string()))?;
        Ok(Self {
            detector,
            image,
            params: TagParams {
                tagsize: tag_size_m,
                fx: intr.fx_px,
                fy: intr.fy_px,
                cx: intr.cx_px,
                cy: intr.cy_px,
            },
            cfg: cfg.clone(),
            up_c: None,
        })
    }

    /// The detector of `cfg`'s rendered camera, without the up prior.
    pub fn for_camera(cfg: &super::config::CameraConfig) -> Result<Self, CameraError> {
        let r = &cfg.rendered;
        Self::new(&r.apriltag, &r.intrinsics, r.tags.size_m)
    }

    /// [`Self::for_camera`] with the world's up of its placement ([`Self::with_up`]).
    pub fn for_camera_with_up(cfg: &super::config::CameraConfig) -> Result<Self, CameraError> {
        let up_c = cfg.world_from_camera.isometry().rotation.inverse() * Vector3::z();
        Ok(Self::for_camera(cfg)?.with_up(up_c))
    }

    /// Settles the planar ambiguity by the world's up, `up_c` in the camera frame (see
    /// [`AprilTagConfig::up_prior_ratio`]); without it an ambiguous pose is refused.
    pub fn with_up(mut self, up_c: Vector3<f64>) -> Self {
        self.up_c = up_c.try_normalize(1e-12);
        self
    }

    /// Detects the tags of `frame` (of the configured size) and estimates their poses.
    pub fn detect(&mut self, frame: &GrayImage) -> Result<FrameDetections, CameraError> {
        let full = Rect {
            x0: 0,
            y0: 0,
            x1: frame.width as usize,
            y1: frame.height as usize,
        };
        self.detect_in(frame, &[full])
    }

    /// Detects the tags inside the windows of `frame` (a tracker's search regions; the whole
    /// frame is one window). Each window is searched on its own, with the principal point
    /// moved by the window's corner so that poses stay in the camera frame; corners are in
    /// frame pixels. An id found in two windows counts as repeated.
    pub fn detect_in(
        &mut self,
        frame: &GrayImage,
        windows: &[Rect],
    ) -> Result<FrameDetections, CameraError> {
        let (w, h) = (self.image.width(), self.image.height());
        if frame.width as usize != w || frame.height as usize != h || frame.pixels.len() != w * h {
            return Err(CameraError::Detector(format!(
                "frame {}×{} does not match the detector's {w}×{h}",
                frame.width, frame.height
            )));
        }
        let mut out = FrameDetections::default();
        for r in windows {
            let r = r.grown(0, w, h);
            if r.is_empty() {
                continue;
            }
            let (rw, rh) = (r.x1 - r.x0, r.y1 - r.y0);
            let whole = rw == w && rh == h;
            let mut crop;
            let image = if whole {
                &mut self.image
            } else {
                crop = Image::zeros_with_stride(rw, rh, rw)
                    .map_err(|e| CameraError::Detector(e.to_string()))?;
                &mut crop
            };
            let stride = image.stride();
            let buf = image.as_slice_mut();
            for y in 0..rh {
                let src = (r.y0 + y) * w + r.x0;
                buf[y * stride..y * stride + rw].copy_from_slice(&frame.pixels[src..src + rw]);
            }
            let params = TagParams {
                cx: self.params.cx - r.x0 as f64,
                cy: self.params.cy - r.y0 as f64,
                ..self.params.clone()
            };
            let detections = self.detector.detect(image);
            self.accept(&detections, &params, [r.x0 as f64, r.y0 as f64], &mut out);
        }
        // A repeated id: a false detection or two tags with one id; trust neither.
        let mut ids: Vec<u32> = out.accepted.iter().map(|o| o.tag_id).collect();
        ids.sort_unstable();
        let dup: Vec<u32> = ids
            .windows(2)
            .filter(|p| p[0] == p[1])
            .map(|p| p[0])
            .collect();
        if !dup.is_empty() {
            out.accepted.retain(|o| {
                let d = dup.contains(&o.tag_id);
                if d {
                    out.refused.push((o.tag_id, Refusal::Duplicate));
                }
                !d
            });
        }
        Ok(out)
    }

    /// The checks and the pose of each detection of one window at `offset` px.
    fn accept(
        &self,
        detections: &[apriltag::Detection],
        params: &TagParams,
        offset: [f64; 2],
        out: &mut FrameDetections,
    ) {
        for d in detections {
            let id = d.id() as u32;
            if d.decision_margin() < self.cfg.min_decision_margin {
                out.refused.push((id, Refusal::LowMargin));
                continue;
            }
            let mut poses: Vec<(f64, Isometry3<f64>)> = d
                .estimate_tag_pose_orthogonal_iteration(params, self.cfg.pose_iterations as usize)
                .into_iter()
                .filter_map(|p| {
                    let r = p.pose.rotation().data().to_vec();
                    let t = p.pose.translation().data().to_vec();
                    to_isometry(&r, &t)
                        .filter(|_| p.error.is_finite())
                        .map(|iso| (p.error, iso))
                })
                .collect();
            poses.sort_by(|a, b| a.0.total_cmp(&b.0));
            let Some((err, pose)) = poses.first().cloned() else {
                out.refused.push((id, Refusal::PoseFailed));
                continue;
            };
            let other = poses.get(1).map_or(f64::INFINITY, |p| p.0);
            let (err, pose) = match self.up_c {
                Some(up) => {
                    let tilt = |p: &Isometry3<f64>| {
                        (p.rotation * Vector3::z()).dot(&up).clamp(-1.0, 1.0).acos()
                    };
                    let best = poses
                        .iter()
                        .filter(|p| p.0 <= self.cfg.up_prior_ratio * err)
                        .min_by(|a, b| tilt(&a.1).total_cmp(&tilt(&b.1)))
                        .cloned()
                        .unwrap_or((err, pose));
                    if tilt(&best.1) > self.cfg.up_prior_max_tilt_rad && other.is_finite() {
                        out.refused.push((id, Refusal::Ambiguous));
                        continue;
                    }
                    best
                }
                None if other < self.cfg.ambiguity_ratio * err => {
                    out.refused.push((id, Refusal::Ambiguous));
                    continue;
                }
                None => (err, pose),
            };
            out.accepted.push(TagObservation {
                tag_id: id,
                camera_from_tag: pose,
                corners_px: d.corners().map(|[u, v]| [u + offset[0], v + offset[1]]),
                decision_margin: d.decision_margin(),
                hamming: d.hamming() as u32,
                pose_error: err,
                other_pose_error: other,
            });
        }
    }
}

/// AprilTag's row-major R and t (tag frame A in the camera) as `camera_from_tag` in the scene's
/// tag convention; `None` if not finite or not a rotation.
fn to_isometry(r: &[f64], t: &[f64]) -> Option<Isometry3<f64>> {
    if r.len() != 9 || t.len() != 3 || !r.iter().chain(t).all(|v| v.is_finite()) {
        return None;
    }
    let r_ca = Matrix3::from_row_slice(r);
    let r_ct = r_ca * flip();
    if (r_ct.determinant() - 1.0).abs() > 1e-3 {
        return None;
    }
    let rot = Rotation3::from_matrix(&r_ct);
    Some(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_rotation_matrix(&rot),
    ))
}
