//! The rendered camera: a tag drawn at a known pose is found by AprilTag 3 with its pose
//! recovered within bounds that follow from the pixel size; tags out of view or too small are
//! reported as not detected (never as a wrong pose); the floor alone gives no detection.
//!
//! Bounds: with each corner within `E_PX` = 0.5 px of its true image (AprilTag refines edges
//! below the pixel grid, so half a pixel is the rounding an unrefined corner would have), a tag
//! at depth `Z` seen with its shortest side `L` px long has
//! * its centre within `E·Z/f` of the truth across the optical axis,
//! * its depth within `Z·2E/L` (the size ratio `L` changes by at most `2E`),
//! * its in-plane rotation within `2E/L` rad (a side's ends move by `E` each).

use atoc_compute_node::camera::frames::{camera_from_tag, isometry_from_planar, isometry_from_rpy};
use atoc_compute_node::camera::render::PLATE_SCALE;
use atoc_compute_node::camera::rendered::RenderedCamera;
use atoc_compute_node::camera::{
    CameraConfig, CameraEstimator, CameraKind, CameraOutput, DetectOutcome, Renderer, SceneTag,
    Subject, TagInstance, TagPoseDetector, UavTruth, UgvTruth,
};
use nalgebra::{Isometry3, Point3, Vector3};

const E_PX: f64 = 0.5;

fn rendered() -> CameraConfig {
    CameraConfig {
        kind: CameraKind::Rendered,
        ..CameraConfig::default()
    }
}

/// Shortest side, px, of the tag's black square as the camera sees it.
fn shortest_side_px(cfg: &CameraConfig, cam_from_tag: &Isometry3<f64>) -> f64 {
    let h = 0.5 * cfg.rendered.tags.size_m;
    let c: Vec<[f64; 2]> = [(-h, -h), (h, -h), (h, h), (-h, h)]
        .iter()
        .map(|(x, y)| {
            let p = cam_from_tag * Point3::new(*x, *y, 0.0);
            cfg.rendered.intrinsics.project(&p.coords).unwrap()
        })
        .collect();
    (0..4)
        .map(|k| {
            let (a, b) = (c[k], c[(k + 1) % 4]);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Poses across the view: the floor near and far, left and right, any yaw; the quadrotor's
/// tag higher up and tilted.
fn poses() -> Vec<Isometry3<f64>> {
    let mut v = Vec::new();
    for (i, (x, y)) in [
        (2.0, 1.5),
        (-1.0, 0.0),
        (5.0, 3.0),
        (0.0, 4.0),
        (4.0, -1.0),
        (2.0, 3.5),
    ]
    .into_iter()
    .enumerate()
    {
        let yaw = -3.0 + 1.1 * i as f64;
        v.push(isometry_from_rpy([x, y, 0.1], [0.0, 0.0, yaw]));
        v.push(isometry_from_rpy([x, y, 1.2], [0.12, -0.08, yaw + 0.5]));
    }
    v
}

#[test]
fn a_tag_at_a_known_pose_is_detected_within_pixel_bounds() {
    let cfg = rendered();
    let r = &cfg.rendered;
    let w_c = cfg.world_from_camera.isometry();
    let mut renderer = Renderer::for_camera(&cfg, 3).unwrap();
    let mut det = TagPoseDetector::for_camera(&cfg).unwrap();
    let f = r.intrinsics.fx_px;
    for (k, pose) in poses().into_iter().enumerate() {
        let tag_id = 5 + k as u32;
        let frame = renderer
            .render(&[TagInstance {
                tag_id,
                world_from_tag: pose,
            }])
            .clone();
        let found = det.detect(&frame).unwrap();
        assert_eq!(found.refused, vec![], "pose {k}: refused");
        assert_eq!(found.accepted.len(), 1, "pose {k}: {:?}", found.accepted);
        let o = &found.accepted[0];
        assert_eq!(o.tag_id, tag_id);
        let truth = camera_from_tag(&w_c, &pose);
        let z = truth.translation.vector.z;
        let l = shortest_side_px(&cfg, &truth);
        let depth_bound = z * 2.0 * E_PX / l;
        let t = truth.translation.vector;
        let err = o.camera_from_tag.translation.vector - t;
        // Across the axis: the centre's image error plus the share of the depth error that the
        // ray direction carries sideways.
        let lateral_bound = E_PX * z / f + depth_bound * (t.x.hypot(t.y) / z);
        assert!(
            err.z.abs() <= depth_bound,
            "pose {k}: depth error {} > {depth_bound}",
            err.z
        );
        assert!(
            err.x.hypot(err.y) <= lateral_bound,
            "pose {k}: lateral error {} > {lateral_bound}",
            err.x.hypot(err.y)
        );
        // In-plane rotation (about the tag's normal) and tilt of the normal.
        let rel = truth.rotation.inverse() * o.camera_from_tag.rotation;
        let axis_angle = rel.scaled_axis();
        let in_plane = axis_angle.z.abs();
        assert!(
            in_plane <= 2.0 * E_PX / l,
            "pose {k}: in-plane {in_plane} > {}",
            2.0 * E_PX / l
        );
        // The normal is the weakly observed part of a small tag; the bound is the depth bound
        // over half the tag (a corner pair moving by ±δZ).
        let tilt = axis_angle.x.hypot(axis_angle.y);
        let tilt_bound = (2.0 * depth_bound / r.tags.size_m).atan();
        assert!(tilt <= tilt_bound, "pose {k}: tilt {tilt} > {tilt_bound}");
    }
}

#[test]
fn the_floor_alone_gives_no_detection() {
    let cfg = rendered();
    let mut renderer = Renderer::for_camera(&cfg, 1).unwrap();
    let mut det = TagPoseDetector::for_camera(&cfg).unwrap();
    let frame = renderer.render(&[]).clone();
    let found = det.detect(&frame).unwrap();
    assert!(
        found.accepted.is_empty() && found.refused.is_empty(),
        "{found:?}"
    );
    // The image is not blank: floor tiles of two tones and texture.
    let (min, max) = frame
        .pixels
        .iter()
        .fold((255, 0), |(a, b), p| (a.min(*p), b.max(*p)));
    assert!(max - min > 40, "contrast {min}..{max}");
}

fn one_ugv_frame(cfg: &CameraConfig, planar: [f64; 3]) -> (DetectOutcome, usize) {
    let mut cam = RenderedCamera::new(cfg, 2).unwrap();
    let pose = cam.robot_tag_pose(&isometry_from_planar(planar[0], planar[1], planar[2]));
    let out = cam
        .frame(
            1_000,
            &[SceneTag {
                subject: Subject::Ugv("ugv0".into()),
                world_from_tag: pose,
            }],
        )
        .unwrap();
    (out[0], cam.release(u64::MAX).len())
}

#[test]
fn a_tag_out_of_view_or_too_small_is_not_detected() {
    let cfg = rendered();
    // Far outside the field of view (behind the camera's side of the arena).
    let (o, n) = one_ugv_frame(&cfg, [0.0, -30.0, 0.0]);
    assert_eq!((o, n), (DetectOutcome::OutOfView, 0));
    // Half outside the image's left edge: in view by its centre or not, never measured.
    let w_c = cfg.world_from_camera.isometry();
    let edge = edge_point(&cfg, &w_c);
    let (o, n) = one_ugv_frame(&cfg, [edge.x, edge.y, 0.3]);
    assert!(
        matches!(o, DetectOutcome::OutOfView | DetectOutcome::Dropped),
        "{o:?}"
    );
    assert_eq!(n, 0);
    // A 3 cm tag (about 4 px, half a pixel per cell): seen, not readable.
    let mut small = rendered();
    small.rendered.tags.size_m = 0.03;
    let (o, n) = one_ugv_frame(&small, [2.0, 1.5, 1.0]);
    assert_eq!((o, n), (DetectOutcome::Dropped, 0));
}

/// A floor point whose tag straddles the left image edge (the tag centre on the edge).
fn edge_point(cfg: &CameraConfig, w_c: &Isometry3<f64>) -> Vector3<f64> {
    let intr = &cfg.rendered.intrinsics;
    let ray_c = Vector3::new((0.0 - intr.cx_px) / intr.fx_px, 0.0, 1.0);
    let d = w_c.rotation * ray_c;
    let c = w_c.translation.vector;
    let t = -(c.z - cfg.rendered.tags.robot_tag_height_m) / d.z;
    c + d * t
}

#[test]
fn a_tag_hidden_under_another_is_not_measured_and_the_front_one_is() {
    // The quadrotor right above the robot on the camera's ray: it hides the robot's tag.
    let cfg = rendered();
    let w_c = cfg.world_from_camera.isometry();
    let mut cam = RenderedCamera::new(&cfg, 9).unwrap();
    let ugv = cam.robot_tag_pose(&isometry_from_planar(2.0, 1.0, 0.3));
    let c = w_c.translation.vector;
    let p = ugv.translation.vector;
    let above = p + (c - p) * (1.0 / (c - p).z); // 1 m up the ray
    let uav = isometry_from_rpy([above.x, above.y, above.z], [0.0, 0.0, 0.3]);
    let out = cam
        .frame(
            0,
            &[
                SceneTag {
                    subject: Subject::Uav,
                    world_from_tag: uav,
                },
                SceneTag {
                    subject: Subject::Ugv("ugv0".into()),
                    world_from_tag: ugv,
                },
            ],
        )
        .unwrap();
    assert_eq!(out, vec![DetectOutcome::Queued, DetectOutcome::Dropped]);
    let got = cam.release(0);
    assert_eq!(got.len(), 1);
    assert_eq!(got[0].subject, Subject::Uav);
    let err = (got[0].world_from_tag.translation.vector - above).norm();
    assert!(err < 0.1, "{err}");
}

#[test]
fn the_rendered_estimator_tracks_a_moving_pair() {
    let mut est = CameraEstimator::new(rendered(), 4).unwrap();
    let mut last = None;
    for k in 0..30u64 {
        let t = k as f64 / 30.0;
        let uav = UavTruth {
            position_m: [1.0 + 0.3 * t, 2.0, 1.0],
            rpy_rad: [0.0, 0.0, 0.2],
        };
        let ugv = UgvTruth {
            robot_id: "ugv0",
            x_m: 1.0 + 0.3 * t,
            y_m: 0.5,
            yaw_rad: 0.1,
        };
        for o in est.observe(k * 33_333_333, &uav, &[ugv]).unwrap() {
            if let CameraOutput::Agent(a) = o {
                last = Some((t, a));
            }
        }
    }
    let s = est.stats();
    assert_eq!(s.frames, 30);
    assert_eq!(s.detections, 60, "{s:?}");
    let (t, a) = last.unwrap();
    assert!(
        (a.x_m - 1.0 - 0.3 * t).abs() < 0.02 && (a.y_m - 0.5).abs() < 0.02,
        "{a:?}"
    );
    assert!((a.vx_mps - 0.3).abs() < 0.1, "{a:?}");
    assert!(est.last_image().is_some());
    let _ = PLATE_SCALE;
}

#[test]
fn the_shipped_calibration_parses_and_belongs_to_the_default_camera() {
    use atoc_compute_node::camera::calibration::{CalibrationFile, SHIPPED};
    let f = CalibrationFile::from_toml_str(SHIPPED).unwrap();
    assert!(
        f.matches(&rendered()),
        "made with another camera: {:?}",
        f.geometry
    );
    let mut moved = rendered();
    moved.world_from_camera.position_m[2] += 0.5;
    assert!(!f.matches(&moved));
    let d = &f.detector;
    assert!(d.reference_distance_m.is_some());
    assert!((0.0..1.0).contains(&d.dropout_probability));
    // The fit is a weighted mean of the binned errors: each σ lies within the bins' range.
    let lateral_max = f.bin.iter().map(|b| b.lateral_rms_m).fold(0.0, f64::max);
    assert!(
        d.position_std_m[0] > 0.0 && d.position_std_m[0] <= 2.0 * lateral_max,
        "{d:?}"
    );
    assert!(f.bin.iter().map(|b| b.frames).sum::<u64>() > 100);
    // The fitted table runs the model.
    let model = CameraConfig {
        detector: d.clone(),
        ..CameraConfig::default()
    };
    CameraEstimator::new(model, 1).unwrap();
}

#[test]
fn with_the_worlds_up_the_chosen_solution_of_a_near_flat_tag_is_the_true_one() {
    // Near the camera's foot a tag is seen 10–20° off its normal, where the two solutions of
    // the planar ambiguity are closest; the prior takes the one nearest up, and it must be
    // the one within the tilt bound of the truth.
    let cfg = rendered();
    let r = &cfg.rendered;
    let w_c = cfg.world_from_camera.isometry();
    let up_c = w_c.rotation.inverse() * Vector3::z();
    let mut renderer = Renderer::for_camera(&cfg, 11).unwrap();
    let mut det = TagPoseDetector::for_camera(&cfg).unwrap().with_up(up_c);
    let mut measured = 0;
    // Flat (robot) and tilted (quadrotor, up to 0.15 rad) tags over the near half of the view.
    for k in 0..24 {
        let (x, y) = (1.0 + 0.1 * (k % 6) as f64, -1.2 + 0.2 * (k / 6) as f64);
        let (z, tilt_in) = if k % 2 == 0 {
            (0.1, [0.0, 0.0])
        } else {
            (1.2, [0.15 * ((k % 3) as f64 - 1.0), 0.1])
        };
        let pose = isometry_from_rpy([x, y, z], [tilt_in[0], tilt_in[1], 0.5 * k as f64]);
        let truth = camera_from_tag(&w_c, &pose);
        let frame = renderer
            .render(&[TagInstance {
                tag_id: 3,
                world_from_tag: pose,
            }])
            .clone();
        let found = det.detect(&frame).unwrap();
        let Some(o) = found.accepted.first() else {
            continue;
        };
        measured += 1;
        let z = truth.translation.vector.z;
        let depth_bound = z * 2.0 * E_PX / shortest_side_px(&cfg, &truth);
        let tilt_bound = (2.0 * depth_bound / r.tags.size_m).atan();
        let rel = truth.rotation.inverse() * o.camera_from_tag.rotation;
        let a = rel.scaled_axis();
        let tilt = a.x.hypot(a.y);
        assert!(tilt <= tilt_bound, "frame {k}: tilt {tilt} > {tilt_bound}");
    }
    assert!(measured >= 22, "{measured} of 24 measured");
}
