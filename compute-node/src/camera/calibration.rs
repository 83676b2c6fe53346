//! Calibration of the fast model (`kind = "model"`) from the rendered camera: tags are drawn at
//! poses across the arena, detected, and the pose error and the misses are measured against
//! the distance and the viewing angle; the model's parameters are fitted to them and shipped
//! (`compute-node/calibration/rendered_camera.toml`, written by the `calibrate_camera`
//! example, read back in a test that checks it against the configured geometry).
//!
//! Fit: the pinhole scaling the model applies ([`super::DetectorConfig::reference_distance_m`])
//! — lateral error ∝ d, depth error ∝ d² — by least squares through the origin on the
//! per-sample squared errors: `σ_x,ref² = Σ e_x² / Σ (d/d_ref)²`, and likewise with `(d/d_ref)⁴`
//! for depth; the orientation error as its RMS; the dropout as the miss rate over the poses in
//! view.

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::config::{CameraConfig, DetectorConfig};
use super::error::CameraError;
use super::frames::camera_from_tag;
use super::imaging::Intrinsics;
use super::render::{Renderer, TagInstance};
use super::tag_detection::TagPoseDetector;

/// The camera the calibration was made with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationGeometry {
    pub position_m: [f64; 3],
    pub rpy_rad: [f64; 3],
    pub intrinsics: Intrinsics,
    pub tag_size_m: f64,
}

/// One distance × angle cell of the measurements.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationBin {
    /// Lower edges of the cell: distance to the camera, m; angle between the tag's normal and
    /// the ray to the camera, degrees.
    pub distance_m: f64,
    pub angle_deg: f64,
    pub frames: u64,
    pub detected: u64,
    /// RMS position error across the optical axis and along it, m (detected frames only).
    pub lateral_rms_m: f64,
    pub depth_rms_m: f64,
    pub orientation_rms_rad: f64,
}

/// What the `calibrate_camera` example writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    pub geometry: CalibrationGeometry,
    /// The fitted model: the `[compute_node.camera.detector]` table for `kind = "model"`.
    pub detector: DetectorConfig,
    pub bin: Vec<CalibrationBin>,
}

/// The shipped calibration of the default camera.
pub const SHIPPED: &str = include_str!("../../calibration/rendered_camera.toml");

impl CalibrationFile {
    pub fn from_toml_str(text: &str) -> Result<Self, String> {
        let f: Self = toml_parse(text)?;
        f.detector.validate().map_err(|e| e.to_string())?;
        Ok(f)
    }

    /// Does this calibration belong to the camera of `cfg` (same placement, sensor, tags)?
    pub fn matches(&self, cfg: &CameraConfig) -> bool {
        let g = &self.geometry;
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9);
        close(&g.position_m, &cfg.world_from_camera.position_m)
            && close(&g.rpy_rad, &cfg.world_from_camera.rpy_rad)
            && g.intrinsics == cfg.rendered.intrinsics
            && (g.tag_size_m - cfg.rendered.tags.size_m).abs() <= 1e-12
    }
}

fn toml_parse<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    atoc_bus::parse_toml(text)
}

/// One measured frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub distance_m: f64,
    pub angle_rad: f64,
    /// `None`: in view and not detected (or refused).
    pub error: Option<SampleError>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleError {
    /// Camera-frame position error, m.
    pub position_m: [f64; 3],
    pub orientation_rad: f64,
}

/// The samples, and the render and detection times per frame, s.
pub type Measured = (Vec<Sample>, Vec<f64>, Vec<f64>);

/// Renders each pose `frames` times (fresh noise each time) and measures the detections.
/// Also returns the render and detection times per frame, s, measured by `clock`.
pub fn measure(
    cfg: &CameraConfig,
    poses: &[Isometry3<f64>],
    frames: usize,
    seed: u64,
    mut clock: impl FnMut() -> f64,
) -> Result<Measured, CameraError> {
    let r = &cfg.rendered;
    let w_c = cfg.world_from_camera.isometry();
    let mut renderer = Renderer::for_camera(cfg, seed)?;
    let mut det = TagPoseDetector::for_camera_with_up(cfg)?;
    let (mut samples, mut render_s, mut detect_s) = (Vec::new(), Vec::new(), Vec::new());
    for (k, pose) in poses.iter().enumerate() {
        let truth = camera_from_tag(&w_c, pose);
        let t = truth.translation.vector;
        let normal = truth.rotation * nalgebra::Vector3::z();
        let angle = (-t.normalize()).dot(&normal).clamp(-1.0, 1.0).acos();
        let tag_id = (k % 500) as u32;
        // Out of view: not a miss of the detector (the model counts those apart).
        if r.intrinsics.project(&t).is_none_or(|[u, v]| {
            !(0.0..f64::from(r.intrinsics.width_px)).contains(&u)
                || !(0.0..f64::from(r.intrinsics.height_px)).contains(&v)
        }) {
            continue;
        }
        for _ in 0..frames {
            let t0 = clock();
            let frame = renderer
                .render(&[TagInstance {
                    tag_id,
                    world_from_tag: *pose,
                }])
                .clone();
            let t1 = clock();
            let found = det.detect(&frame)?;
            let t2 = clock();
            render_s.push(t1 - t0);
            detect_s.push(t2 - t1);
            let error = found.accepted.iter().find(|o| o.tag_id == tag_id).map(|o| {
                let e = o.camera_from_tag.translation.vector - t;
                SampleError {
                    position_m: [e.x, e.y, e.z],
                    orientation_rad: (truth.rotation.inverse() * o.camera_from_tag.rotation)
                        .angle(),
                }
            });
            samples.push(Sample {
                distance_m: t.norm(),
                angle_rad: angle,
                error,
            });
        }
    }
    Ok((samples, render_s, detect_s))
}

/// Fits the model (see the module docs) with `d_ref`, keeping `base`'s latency, and bins the
/// samples by `distance_step_m` × `angle_step_deg`.
pub fn fit(
    samples: &[Sample],
    d_ref: f64,
    base: &DetectorConfig,
    distance_step_m: f64,
    angle_step_deg: f64,
) -> (DetectorConfig, Vec<CalibrationBin>) {
    let (mut sx, mut sy, mut sz, mut s2, mut s4, mut so) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut n = 0.0;
    for s in samples {
        if let Some(e) = &s.error {
            let q = (s.distance_m / d_ref).powi(2);
            sx += e.position_m[0].powi(2);
            sy += e.position_m[1].powi(2);
            sz += e.position_m[2].powi(2);
            s2 += q;
            s4 += q * q;
            so += e.orientation_rad.powi(2);
            n += 1.0;
        }
    }
    let detected = n;
    let total = samples.len() as f64;
    let detector = DetectorConfig {
        position_std_m: if n > 0.0 {
            [(sx / s2).sqrt(), (sy / s2).sqrt(), (sz / s4).sqrt()]
        } else {
            base.position_std_m
        },
        orientation_std_rad: if n > 0.0 {
            (so / n / 3.0).sqrt()
        } else {
            base.orientation_std_rad
        },
        dropout_probability: if total > 0.0 {
            1.0 - detected / total
        } else {
            0.0
        },
        latency_s: base.latency_s,
        reference_distance_m: Some(d_ref),
    };
    let mut bins: Vec<CalibrationBin> = Vec::new();
    for s in samples {
        let d0 = (s.distance_m / distance_step_m).floor() * distance_step_m;
        let a0 = (s.angle_rad.to_degrees() / angle_step_deg).floor() * angle_step_deg;
        let i = match bins
            .iter()
            .position(|b| b.distance_m == d0 && b.angle_deg == a0)
        {
            Some(i) => i,
            None => {
                bins.push(CalibrationBin {
                    distance_m: d0,
                    angle_deg: a0,
                    frames: 0,
                    detected: 0,
                    lateral_rms_m: 0.0,
                    depth_rms_m: 0.0,
                    orientation_rms_rad: 0.0,
                });
                bins.len() - 1
            }
        };
        let b = &mut bins[i];
        b.frames += 1;
        if let Some(e) = &s.error {
            b.detected += 1;
            // Sums of squares for now; turned into RMS below.
            b.lateral_rms_m += e.position_m[0].powi(2) + e.position_m[1].powi(2);
            b.depth_rms_m += e.position_m[2].powi(2);
            b.orientation_rms_rad += e.orientation_rad.powi(2);
        }
    }
    for b in &mut bins {
        let k = b.detected.max(1) as f64;
        b.lateral_rms_m = (b.lateral_rms_m / k).sqrt();
        b.depth_rms_m = (b.depth_rms_m / k).sqrt();
        b.orientation_rms_rad = (b.orientation_rms_rad / k).sqrt();
    }
    bins.sort_by(|a, b| {
        a.distance_m
            .total_cmp(&b.distance_m)
            .then(a.angle_deg.total_cmp(&b.angle_deg))
    });
    (detector, bins)
}
