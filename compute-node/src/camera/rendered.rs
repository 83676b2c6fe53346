//! The rendered camera: each frame is drawn from the true poses ([`Renderer`]) and the tags are
//! found in it by AprilTag 3 ([`TagPoseDetector`]); a tag pose becomes a world pose through
//! the extrinsics, `T_WT = T_WC·T_CT`, and waits for the configured latency like the model's.
//!
//! Per vehicle and frame the outcome is one of: measured; out of view (its tag's centre
//! projects outside the image or behind the camera); refused (the detector found it but the
//! decision margin, the pose ambiguity or a repeated id made it untrustworthy); not detected
//! (in view, not found: too small, occluded, seen edge-on). Only "measured" reaches a filter;
//! the filters predict through the rest.

use std::collections::{BTreeMap, VecDeque};

use nalgebra::{Isometry3, Point3};

use super::config::CameraConfig;
use super::detector::{DetectOutcome, Detection, Subject};
use super::error::CameraError;
use super::frames::{camera_from_tag, world_from_tag};
use super::imaging::RenderedConfig;
use super::render::{GrayImage, Renderer, TagInstance};
use super::tag_detection::{FrameDetections, TagPoseDetector};
use super::tracking::TagTracker;

/// The renderer, the detector and the latency queue of one camera.
pub struct RenderedCamera {
    cfg: RenderedConfig,
    world_from_camera: Isometry3<f64>,
    renderer: Renderer,
    detector: TagPoseDetector,
    latency_ns: u64,
    pending: VecDeque<Detection>,
    last: FrameDetections,
    tracker: TagTracker,
    frames: u64,
    /// The last frame was rendered whole and is one to publish.
    publish_last: bool,
    /// Pixels rendered and searched, over all frames (the tracker's saving).
    searched_px: u64,
}

/// A vehicle in a frame: who it is and where its tag is.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneTag {
    pub subject: Subject,
    pub world_from_tag: Isometry3<f64>,
}

impl RenderedCamera {
    pub fn new(cfg: &CameraConfig, seed: u64) -> Result<Self, CameraError> {
        let r = &cfg.rendered;
        r.validate()?;
        let world_from_camera = cfg.world_from_camera.isometry();
        Ok(Self {
            renderer: Renderer::for_camera(cfg, seed)?,
            detector: TagPoseDetector::for_camera_with_up(cfg)?,
            cfg: r.clone(),
            world_from_camera,
            latency_ns: (cfg.detector.latency_s * 1e9).round() as u64,
            pending: VecDeque::new(),
            last: FrameDetections::default(),
            tracker: TagTracker::new(r.tracking.clone()),
            frames: 0,
            publish_last: false,
            searched_px: 0,
        })
    }

    /// The tag id of a vehicle, if it has one.
    pub fn tag_id(&self, subject: &Subject) -> Option<u32> {
        match subject {
            Subject::Uav => Some(self.cfg.tags.uav_id),
            Subject::Ugv(robot) => self.cfg.tags.robot_tag(robot),
        }
    }

    /// The world pose of a robot's tag (on its chassis, `robot_tag_height_m` up).
    pub fn robot_tag_pose(&self, planar: &Isometry3<f64>) -> Isometry3<f64> {
        let mut p = *planar;
        p.translation.vector.z += self.cfg.tags.robot_tag_height_m;
        p
    }

    /// Renders and detects one frame taken at `t_ns`; returns one outcome per vehicle, in the
    /// order given. Vehicles whose pose is not finite are not drawn.
    pub fn frame(
        &mut self,
        t_ns: u64,
        scene: &[SceneTag],
    ) -> Result<Vec<DetectOutcome>, CameraError> {
        let finite: Vec<bool> = scene.iter().map(|s| is_finite(&s.world_from_tag)).collect();
        let tags: Vec<TagInstance> = scene
            .iter()
            .zip(&finite)
            .filter(|(_, f)| **f)
            .filter_map(|(s, _)| {
                self.tag_id(&s.subject).map(|tag_id| TagInstance {
                    tag_id,
                    world_from_tag: s.world_from_tag,
                })
            })
            .collect();
        let every = u64::from(self.cfg.publish.every_frames);
        let publish = every > 0 && self.frames.is_multiple_of(every);
        self.frames += 1;
        let full = self.renderer.full_rect();
        let windows = match self.tracker.plan(full.x1, full.y1) {
            Some(w) if !publish => w,
            _ => vec![full],
        };
        let windowed = windows != [full];
        self.renderer.render_in(&tags, &windows);
        self.publish_last = publish;
        self.searched_px += windows.iter().map(|r| r.area() as u64).sum::<u64>();
        let found = self.detector.detect_in(self.renderer.image(), &windows)?;
        let ids: Vec<u32> = tags.iter().map(|t| t.tag_id).collect();
        self.tracker.update(windowed, &found, &ids);
        let mut outcomes = Vec::with_capacity(scene.len());
        let by_id: BTreeMap<u32, &super::tag_detection::TagObservation> =
            found.accepted.iter().map(|o| (o.tag_id, o)).collect();
        for (s, ok) in scene.iter().zip(finite) {
            if !ok {
                outcomes.push(DetectOutcome::NonFinite);
                continue;
            }
            let Some(id) = self.tag_id(&s.subject) else {
                outcomes.push(DetectOutcome::OutOfView); // no tag: the camera cannot tell it
                continue;
            };
            if let Some(o) = by_id.get(&id) {
                self.pending.push_back(Detection {
                    subject: s.subject.clone(),
                    taken_ns: t_ns,
                    available_ns: t_ns.saturating_add(self.latency_ns),
                    camera_from_tag: o.camera_from_tag,
                    world_from_tag: world_from_tag(&self.world_from_camera, &o.camera_from_tag),
                });
                outcomes.push(DetectOutcome::Queued);
            } else if found.refused.iter().any(|(r, _)| *r == id) {
                outcomes.push(DetectOutcome::Refused);
            } else if self.in_view(&s.world_from_tag) {
                outcomes.push(DetectOutcome::Dropped);
            } else {
                outcomes.push(DetectOutcome::OutOfView);
            }
        }
        self.last = found;
        Ok(outcomes)
    }

    /// The tag's centre projects inside the image, in front of the camera.
    pub fn in_view(&self, world_from_tag_pose: &Isometry3<f64>) -> bool {
        let c = camera_from_tag(&self.world_from_camera, world_from_tag_pose);
        let p: Point3<f64> = c * Point3::origin();
        let intr = self.renderer.intrinsics();
        intr.project(&p.coords).is_some_and(|[u, v]| {
            (0.0..f64::from(intr.width_px)).contains(&u)
                && (0.0..f64::from(intr.height_px)).contains(&v)
        })
    }

    /// Removes and returns, oldest first, every detection available at `t_ns`.
    pub fn release(&mut self, t_ns: u64) -> Vec<Detection> {
        let mut out = Vec::new();
        while self.pending.front().is_some_and(|d| d.available_ns <= t_ns) {
            out.extend(self.pending.pop_front());
        }
        out
    }

    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// The last frame. With the tracker on, only its search windows are new unless it was
    /// rendered whole ([`Self::published_frame`]).
    pub fn image(&self) -> &GrayImage {
        self.renderer.image()
    }

    /// The last frame if it is one of the `publish.every_frames` (always rendered whole).
    pub fn published_frame(&self) -> Option<&GrayImage> {
        self.publish_last.then(|| self.renderer.image())
    }

    /// Frames taken, and the mean share of their pixels rendered and searched.
    pub fn searched_share(&self) -> (u64, f64) {
        let full = self.renderer.full_rect().area() as f64;
        let mean = self.searched_px as f64 / (self.frames.max(1) as f64 * full);
        (self.frames, mean)
    }

    /// What the detector made of the last frame (ids unknown to the scene included).
    pub fn last_detections(&self) -> &FrameDetections {
        &self.last
    }

    pub fn config(&self) -> &RenderedConfig {
        &self.cfg
    }
}

fn is_finite(p: &Isometry3<f64>) -> bool {
    p.translation
        .vector
        .iter()
        .chain(p.rotation.coords.iter())
        .all(|v| v.is_finite())
}
