//! Search windows for the rendered camera: a tag found in one frame is searched for in the next
//! only around where it was, as a tracking detector does. AprilTag's cost grows with the pixels
//! it reads, and two tags of about 50 px in a 1280 × 960 frame leave most of it empty.
//!
//! A frame is searched whole when nothing is tracked, when a track was lost in the frame
//! before (the tag moved out of its window, or was hidden), and every `full_every_frames`
//! frames (a tag that was never found, or newly in view, is found there). The windows come
//! only from earlier detections, never from the true poses.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::error::CameraError;
use super::render::{Rect, bounds};
use super::tag_detection::FrameDetections;

/// The tracker's settings (`[compute_node.camera.rendered.tracking]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingConfig {
    /// Search windows around the tracked tags; `false` searches every frame whole. Default
    /// true.
    pub enabled: bool,
    /// One frame in this many is searched whole. Default 30 (1 s at 30 fps).
    pub full_every_frames: u32,
    /// A window is the box of the tag's corners grown on each side by this many times the
    /// box's longer side, plus `margin_px`. Default 1 (room for the plate and the quiet zone
    /// the quad finder needs).
    pub grow_sides: f64,
    /// Default 24 px: 7 px is the quadrotor's motion between frames at 1.5 m/s, 8 m away.
    pub margin_px: f64,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            full_every_frames: 30,
            grow_sides: 1.0,
            margin_px: 24.0,
        }
    }
}

impl TrackingConfig {
    pub fn validate(&self) -> Result<(), CameraError> {
        for (field, v) in [
            ("tracking.grow_sides", self.grow_sides),
            ("tracking.margin_px", self.margin_px),
        ] {
            atoc_control::check::non_negative(field, v)?;
        }
        if self.full_every_frames == 0 {
            return Err(CameraError::InvalidConfig(
                atoc_control::check::InvalidValue {
                    field: "tracking.full_every_frames".into(),
                    value: 0.0,
                    expected: "at least 1",
                },
            ));
        }
        Ok(())
    }
}

/// Where each tracked tag's corners were last seen, and the search plan of the next frame.
#[derive(Debug, Clone, Default)]
pub struct TagTracker {
    cfg: TrackingConfig,
    tracks: BTreeMap<u32, [[f64; 2]; 4]>,
    lost_last: bool,
    frames: u64,
}

impl TagTracker {
    pub fn new(cfg: TrackingConfig) -> Self {
        Self {
            cfg,
            ..Self::default()
        }
    }

    /// The windows to search in the next frame of a `w × h` image; `None`: the whole frame.
    pub fn plan(&self, w: usize, h: usize) -> Option<Vec<Rect>> {
        let due = self
            .frames
            .is_multiple_of(u64::from(self.cfg.full_every_frames));
        if !self.cfg.enabled || due || self.lost_last || self.tracks.is_empty() {
            return None;
        }
        let mut windows: Vec<Rect> = Vec::new();
        for c in self.tracks.values() {
            let mut r = self.window(c, w, h);
            // Overlapping windows are searched as one (a tag straddling both is found once).
            while let Some(i) = windows.iter().position(|o| o.overlaps(&r)) {
                r = r.union(&windows.swap_remove(i));
            }
            windows.push(r);
        }
        Some(windows)
    }

    fn window(&self, corners: &[[f64; 2]; 4], w: usize, h: usize) -> Rect {
        let [u0, v0, u1, v1] = bounds(corners);
        let grow = self.cfg.grow_sides * (u1 - u0).max(v1 - v0) + self.cfg.margin_px;
        let clip = |x: f64, max: usize| x.clamp(0.0, max as f64) as usize;
        Rect {
            x0: clip((u0 - grow).floor(), w),
            y0: clip((v0 - grow).floor(), h),
            x1: clip((u1 + grow).ceil() + 1.0, w),
            y1: clip((v1 + grow).ceil() + 1.0, h),
        }
    }

    /// Takes what the frame searched as `plan` gave: accepted tags of `tracked_ids` are
    /// (re)tracked; a tracked tag neither accepted nor refused (still there, not trusted) is
    /// lost, and a window search that lost one makes the next frame a whole one.
    pub fn update(&mut self, windowed: bool, found: &FrameDetections, tracked_ids: &[u32]) {
        self.frames += 1;
        let mut lost = false;
        self.tracks.retain(|id, _| {
            let seen = found.accepted.iter().any(|o| o.tag_id == *id)
                || found.refused.iter().any(|(r, _)| r == id);
            lost |= !seen;
            seen
        });
        for o in &found.accepted {
            if tracked_ids.contains(&o.tag_id) {
                self.tracks.insert(o.tag_id, o.corners_px);
            }
        }
        self.lost_last = windowed && lost;
    }

    pub fn tracked(&self) -> usize {
        self.tracks.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::tag_detection::{Refusal, TagObservation};
    use nalgebra::Isometry3;

    fn seen(id: u32, u: f64, v: f64) -> TagObservation {
        TagObservation {
            tag_id: id,
            camera_from_tag: Isometry3::identity(),
            corners_px: [[u, v], [u + 20.0, v], [u + 20.0, v + 10.0], [u, v + 10.0]],
            decision_margin: 100.0,
            hamming: 0,
            pose_error: 0.0,
            other_pose_error: f64::INFINITY,
        }
    }

    fn found(obs: Vec<TagObservation>) -> FrameDetections {
        FrameDetections {
            accepted: obs,
            refused: Vec::new(),
        }
    }

    #[test]
    fn windows_follow_the_tracks_and_the_whole_frame_comes_back_when_due_or_lost() {
        let mut t = TagTracker::new(TrackingConfig::default());
        assert_eq!(t.plan(1000, 800), None, "nothing tracked yet");
        t.update(false, &found(vec![seen(0, 100.0, 200.0)]), &[0, 1]);
        // 20 px longer side: grown by 20 + 24 on every side.
        let w = t.plan(1000, 800).unwrap();
        assert_eq!(
            w,
            vec![Rect {
                x0: 56,
                y0: 156,
                x1: 165,
                y1: 255
            }]
        );
        // Refused: still there, still tracked.
        let refused = FrameDetections {
            accepted: vec![],
            refused: vec![(0, Refusal::Ambiguous)],
        };
        t.update(true, &refused, &[0, 1]);
        assert_eq!(t.tracked(), 1);
        assert!(t.plan(1000, 800).is_some());
        // Lost in a window: the next frame is whole, and after a whole miss, windows again
        // only once something is tracked.
        t.update(true, &found(vec![]), &[0, 1]);
        assert_eq!(t.plan(1000, 800), None);
        t.update(false, &found(vec![seen(1, 960.0, 780.0)]), &[0, 1]);
        let w = t.plan(1000, 800).unwrap();
        assert_eq!((w[0].x1, w[0].y1), (1000, 800), "clipped to the image");
        // Ids outside the scene are not tracked.
        let mut u = TagTracker::new(TrackingConfig::default());
        u.update(false, &found(vec![seen(7, 0.0, 0.0)]), &[0, 1]);
        assert_eq!(u.tracked(), 0);
    }

    #[test]
    fn every_nth_frame_is_whole_and_overlapping_windows_merge() {
        let cfg = TrackingConfig {
            full_every_frames: 4,
            ..TrackingConfig::default()
        };
        let mut t = TagTracker::new(cfg);
        let two = found(vec![seen(0, 100.0, 100.0), seen(1, 130.0, 105.0)]);
        let mut plans = Vec::new();
        for k in 0..8 {
            let p = t.plan(1000, 800);
            plans.push(p.is_none());
            t.update(p.is_some(), &two, &[0, 1]);
            if k > 0
                && let Some(w) = p
            {
                assert_eq!(w.len(), 1, "overlapping windows merge: {w:?}");
                assert!(w[0].x0 <= 100 && w[0].x1 >= 150);
            }
        }
        assert_eq!(
            plans,
            vec![true, false, false, false, true, false, false, false]
        );
    }

    #[test]
    fn a_bad_setting_is_refused() {
        for cfg in [
            TrackingConfig {
                full_every_frames: 0,
                ..TrackingConfig::default()
            },
            TrackingConfig {
                margin_px: f64::NAN,
                ..TrackingConfig::default()
            },
            TrackingConfig {
                grow_sides: -1.0,
                ..TrackingConfig::default()
            },
        ] {
            assert!(cfg.validate().is_err(), "{cfg:?}");
        }
    }
}
