//! The simulated tag detector: from a vehicle's true pose it produces what an AprilTag
//! detector would, the tag pose in the camera frame with noise, sometimes nothing (dropout),
//! available only `latency` after the frame was taken.
//!
//! Noise model (camera frame): position `p̃_C = p_C + n`, `n ~ N(0, diag(σ_x², σ_y², σ_z²))`,
//! optionally scaled with distance (`reference_distance_m`: σ_x,y ∝ d, σ_z ∝ d²);
//! orientation `R̃_CT = R_CT · exp([δ]×)`, `δ ~ N(0, σ_r² I)` (a small rotation in the tag
//! frame). Draw order per detection (fixed, so a seed reproduces a run): one uniform for the
//! dropout, then three position normals, then three rotation normals; a dropped tag draws only
//! the uniform. Normals are `rand_distr::StandardNormal` from a `ChaCha8Rng`: portable.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::config::DetectorConfig;
use super::error::CameraError;
use super::frames::{camera_from_tag, world_from_tag};

/// Which vehicle a detection is of.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Subject {
    Uav,
    Ugv(String),
}

/// One tag detection, waiting for its latency to pass.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    pub subject: Subject,
    /// When the frame was taken, ns: the time the measurement refers to.
    pub taken_ns: u64,
    /// When the measurement becomes available, ns (`taken_ns + latency`).
    pub available_ns: u64,
    /// The noisy tag pose in the camera frame (what the detector reports).
    pub camera_from_tag: Isometry3<f64>,
    /// The same pose in the world frame (`world_from_camera · camera_from_tag`).
    pub world_from_tag: Isometry3<f64>,
}

/// What happened to one tag in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DetectOutcome {
    /// Measured and queued.
    Queued,
    /// Not detected this frame (dropout).
    Dropped,
    /// Behind the camera (z_C ≤ 0): the camera cannot see it.
    OutOfView,
    /// The true pose had a NaN or infinity: nothing measured.
    NonFinite,
    /// Rendered camera only: found, but untrustworthy (low decision margin, an ambiguous pose,
    /// a repeated id); not measured.
    Refused,
}

/// Noise, dropout and latency of the tag detector, with its own seeded generator.
#[derive(Debug, Clone)]
pub struct TagDetector {
    world_from_camera: Isometry3<f64>,
    position_std_m: Vector3<f64>,
    orientation_std_rad: f64,
    dropout_probability: f64,
    reference_distance_m: Option<f64>,
    latency_ns: u64,
    rng: ChaCha8Rng,
    pending: VecDeque<Detection>,
}

impl TagDetector {
    pub fn new(
        cfg: &DetectorConfig,
        world_from_camera: Isometry3<f64>,
        seed: u64,
    ) -> Result<Self, CameraError> {
        cfg.validate()?;
        Ok(Self {
            world_from_camera,
            position_std_m: Vector3::from(cfg.position_std_m),
            orientation_std_rad: cfg.orientation_std_rad,
            dropout_probability: cfg.dropout_probability,
            reference_distance_m: cfg.reference_distance_m,
            latency_ns: (cfg.latency_s * 1e9).round() as u64,
            rng: ChaCha8Rng::seed_from_u64(seed),
            pending: VecDeque::new(),
        })
    }

    /// The configured latency, ns.
    pub fn latency_ns(&self) -> u64 {
        self.latency_ns
    }

    /// Detections taken but not yet released.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Takes one tag of a frame taken at `t_ns` with true pose `world_from_tag_truth`.
    /// Frames must come in time order (the queue is FIFO and the latency constant).
    pub fn detect(
        &mut self,
        t_ns: u64,
        subject: Subject,
        world_from_tag_truth: &Isometry3<f64>,
    ) -> DetectOutcome {
        let finite = world_from_tag_truth
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
            && world_from_tag_truth
                .rotation
                .coords
                .iter()
                .all(|v| v.is_finite());
        if !finite {
            return DetectOutcome::NonFinite;
        }
        let truth_c = camera_from_tag(&self.world_from_camera, world_from_tag_truth);
        if truth_c.translation.vector.z <= 0.0 {
            return DetectOutcome::OutOfView;
        }
        if self.rng.random::<f64>() < self.dropout_probability {
            return DetectOutcome::Dropped;
        }
        let measured_c = self.perturb(&truth_c);
        self.pending.push_back(Detection {
            subject,
            taken_ns: t_ns,
            available_ns: t_ns.saturating_add(self.latency_ns),
            camera_from_tag: measured_c,
            world_from_tag: world_from_tag(&self.world_from_camera, &measured_c),
        });
        DetectOutcome::Queued
    }

    /// Removes and returns, oldest first, every detection available at `t_ns`.
    pub fn release(&mut self, t_ns: u64) -> Vec<Detection> {
        let mut out = Vec::new();
        while self.pending.front().is_some_and(|d| d.available_ns <= t_ns) {
            out.extend(self.pending.pop_front());
        }
        out
    }

    fn normal(&mut self) -> f64 {
        self.rng.sample(StandardNormal)
    }

    fn perturb(&mut self, camera_from_tag: &Isometry3<f64>) -> Isometry3<f64> {
        let n = Vector3::new(self.normal(), self.normal(), self.normal());
        let d =
            Vector3::new(self.normal(), self.normal(), self.normal()) * self.orientation_std_rad;
        let std = match self.reference_distance_m {
            Some(d_ref) => {
                let s = camera_from_tag.translation.vector.norm() / d_ref;
                self.position_std_m
                    .component_mul(&Vector3::new(s, s, s * s))
            }
            None => self.position_std_m,
        };
        let p = camera_from_tag.translation.vector + n.component_mul(&std);
        let q = camera_from_tag.rotation * UnitQuaternion::from_scaled_axis(d);
        Isometry3::from_parts(Translation3::from(p), q)
    }
}
