//! The rendered camera's search windows: rendering only the windows gives the same pixels there
//! as rendering the whole frame; searching windows finds the same tags, with corners within
//! the half-pixel bound of the whole-frame search; a tracked pair is measured every frame from
//! a small share of the pixels; a tag that jumps out of its window is found again on the next
//! frame, which is searched whole.

use atoc_compute_node::camera::frames::{isometry_from_planar, isometry_from_rpy};
use atoc_compute_node::camera::render::bounds;
use atoc_compute_node::camera::rendered::RenderedCamera;
use atoc_compute_node::camera::{
    CameraConfig, CameraKind, DetectOutcome, Rect, Renderer, SceneTag, Subject, TagInstance,
    TagPoseDetector,
};

fn rendered() -> CameraConfig {
    CameraConfig {
        kind: CameraKind::Rendered,
        ..CameraConfig::default()
    }
}

fn pair(t: f64) -> [TagInstance; 2] {
    [
        TagInstance {
            tag_id: 0,
            world_from_tag: isometry_from_rpy([1.0 + t, 2.0, 1.1], [0.05, -0.03, 0.4 + t]),
        },
        TagInstance {
            tag_id: 1,
            world_from_tag: isometry_from_rpy([3.0 - t, 1.0, 0.1], [0.0, 0.0, -0.7]),
        },
    ]
}

/// Windows around each tag's image, from a whole-frame detection.
fn windows_around(corners: &[[[f64; 2]; 4]], w: usize, h: usize) -> Vec<Rect> {
    corners
        .iter()
        .map(|c| {
            let [u0, v0, u1, v1] = bounds(c);
            let g = (u1 - u0).max(v1 - v0);
            Rect {
                x0: (u0 - g).max(0.0) as usize,
                y0: (v0 - g).max(0.0) as usize,
                x1: ((u1 + g) as usize).min(w),
                y1: ((v1 + g) as usize).min(h),
            }
        })
        .collect()
}

#[test]
fn rendering_windows_gives_the_whole_frames_pixels_inside_them() {
    let mut cfg = rendered();
    cfg.rendered.sensor.noise_std = 0.0; // noise draws differ; the scene and blur must not
    let r = &cfg.rendered;
    let mut whole = Renderer::for_camera(&cfg, 1).unwrap();
    let mut part = Renderer::for_camera(&cfg, 1).unwrap();
    let (w, h) = (
        r.intrinsics.width_px as usize,
        r.intrinsics.height_px as usize,
    );
    // Windows that cut through the tags, touch the image edges and overlap.
    let windows = [
        Rect {
            x0: 0,
            y0: 0,
            x1: 300,
            y1: 200,
        },
        Rect {
            x0: 250,
            y0: 150,
            x1: 900,
            y1: 700,
        },
        Rect {
            x0: w - 40,
            y0: h - 30,
            x1: w,
            y1: h,
        },
    ];
    for t in [0.0, 0.5, 1.0] {
        let tags = pair(t);
        let full = whole.render(&tags).clone();
        part.render_in(&tags, &windows);
        let img = part.image();
        for r in &windows {
            for y in r.y0..r.y1 {
                let (a, b) = (
                    &full.pixels[y * w + r.x0..y * w + r.x1],
                    &img.pixels[y * w + r.x0..y * w + r.x1],
                );
                assert_eq!(a, b, "t {t}: row {y} of {r:?}");
            }
        }
    }
    // After the tags moved, the scene under their old places is the floor again.
    let floor = whole.render(&[]).clone();
    part.render_in(&[], &windows);
    let img = part.image();
    for r in &windows {
        for y in r.y0..r.y1 {
            assert_eq!(
                floor.pixels[y * w + r.x0..y * w + r.x1],
                img.pixels[y * w + r.x0..y * w + r.x1]
            );
        }
    }
}

#[test]
fn searching_windows_finds_what_the_whole_frame_search_finds() {
    let cfg = rendered();
    let r = &cfg.rendered;
    let mut renderer = Renderer::for_camera(&cfg, 2).unwrap();
    let mut det = TagPoseDetector::for_camera(&cfg).unwrap();
    let (w, h) = (
        r.intrinsics.width_px as usize,
        r.intrinsics.height_px as usize,
    );
    for t in [0.0, 0.3, 0.7] {
        let frame = renderer.render(&pair(t)).clone();
        let whole = det.detect(&frame).unwrap();
        assert_eq!(whole.accepted.len(), 2, "t {t}: {whole:?}");
        let corners: Vec<_> = whole.accepted.iter().map(|o| o.corners_px).collect();
        let found = det
            .detect_in(&frame, &windows_around(&corners, w, h))
            .unwrap();
        assert_eq!(found.refused, vec![]);
        assert_eq!(found.accepted.len(), 2);
        for (a, b) in whole.accepted.iter().zip(&found.accepted) {
            assert_eq!(a.tag_id, b.tag_id);
            for (p, q) in a.corners_px.iter().zip(&b.corners_px) {
                let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                // Both are estimates within E_PX = 0.5 px of the truth.
                assert!(d <= 1.0, "t {t}, tag {}: corners {d} px apart", a.tag_id);
            }
            // Both poses are within the depth bound Z·2E/L of the truth (camera_rendered.rs).
            let c = &a.corners_px;
            let l = (0..4)
                .map(|k| {
                    let (p, q) = (c[k], c[(k + 1) % 4]);
                    (p[0] - q[0]).hypot(p[1] - q[1])
                })
                .fold(f64::INFINITY, f64::min);
            let z = a.camera_from_tag.translation.vector.z;
            let bound = 2.0 * z * 2.0 * 0.5 / l;
            let d = (a.camera_from_tag.translation.vector - b.camera_from_tag.translation.vector)
                .norm();
            assert!(
                d <= bound,
                "t {t}, tag {}: poses {d} m apart > {bound}",
                a.tag_id
            );
        }
    }
}

fn scene(cam: &RenderedCamera, uav_x: f64, ugv_x: f64) -> Vec<SceneTag> {
    vec![
        SceneTag {
            subject: Subject::Uav,
            world_from_tag: isometry_from_rpy([uav_x, 2.0, 1.0], [0.0, 0.0, 0.2]),
        },
        SceneTag {
            subject: Subject::Ugv("ugv0".into()),
            world_from_tag: cam.robot_tag_pose(&isometry_from_planar(ugv_x, 0.5, 0.1)),
        },
    ]
}

#[test]
fn a_tracked_pair_is_measured_every_frame_from_a_small_share_of_the_pixels() {
    let mut cam = RenderedCamera::new(&rendered(), 5).unwrap();
    // 90 frames at 30 fps, the quadrotor at 1.5 m/s, the robot at 0.6 m/s. A tag may be
    // refused (an ambiguous pose is the detector's call, window or not), never lost.
    let mut measured = 0;
    for k in 0..90u64 {
        let t = k as f64 / 30.0;
        let s = scene(&cam, 0.5 + 1.5 * t, 0.5 + 0.6 * t);
        for o in cam.frame(k * 33_333_333, &s).unwrap() {
            assert!(
                matches!(o, DetectOutcome::Queued | DetectOutcome::Refused),
                "frame {k}: {o:?}"
            );
            measured += usize::from(o == DetectOutcome::Queued);
        }
    }
    assert!(measured >= 170, "{measured} of 180 measured");
    let (frames, share) = cam.searched_share();
    assert_eq!(frames, 90);
    // Whole frames: 3 publication frames of 90; the rest two windows of about 150 px.
    assert!(share < 0.1, "searched {share:.3} of the pixels");
    assert!(cam.published_frame().is_none());
}

#[test]
fn a_tag_that_jumps_out_of_its_window_is_found_on_the_next_frame() {
    let mut cam = RenderedCamera::new(&rendered(), 6).unwrap();
    for k in 0..5u64 {
        let s = scene(&cam, 1.0, 1.0);
        assert_eq!(
            cam.frame(k * 33_333_333, &s).unwrap(),
            vec![DetectOutcome::Queued; 2]
        );
    }
    // The quadrotor jumps 2 m (no tracker could follow): missed in its old window, then the
    // next frame is searched whole.
    let s = scene(&cam, 3.0, 1.0);
    let out = cam.frame(5 * 33_333_333, &s).unwrap();
    assert_eq!(out, vec![DetectOutcome::Dropped, DetectOutcome::Queued]);
    let out = cam.frame(6 * 33_333_333, &s).unwrap();
    assert_eq!(out, vec![DetectOutcome::Queued; 2]);
}

#[test]
fn with_tracking_off_every_frame_is_searched_whole() {
    let mut cfg = rendered();
    cfg.rendered.tracking.enabled = false;
    let mut cam = RenderedCamera::new(&cfg, 7).unwrap();
    for k in 0..3u64 {
        let s = scene(&cam, 1.0, 1.0);
        cam.frame(k * 33_333_333, &s).unwrap();
    }
    let (frames, share) = cam.searched_share();
    assert_eq!((frames, share), (3, 1.0));
}

#[test]
fn the_same_seed_gives_the_same_measurements() {
    let run = || {
        let mut cam = RenderedCamera::new(&rendered(), 8).unwrap();
        let mut out = Vec::new();
        for k in 0..120u64 {
            let t = k as f64 / 30.0;
            let s = scene(&cam, 0.5 + 1.2 * t, 0.5 + 0.5 * t);
            cam.frame(k * 33_333_333, &s).unwrap();
            for d in cam.release(k * 33_333_333) {
                out.push((k, d.world_from_tag));
            }
        }
        out
    };
    let (a, b) = (run(), run());
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x, y, "frame {}", x.0);
    }
}
