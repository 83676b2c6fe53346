//! The whole camera pipeline: frames, detector noise/dropout/latency, determinism, and the
//! estimates against the truth.

use std::f64::consts::PI;

use atoc_compute_node::camera::frames::{
    camera_from_tag, isometry_from_planar, isometry_from_rpy, world_from_tag, yaw_of,
};
use atoc_compute_node::camera::{
    AgentEstimate, CameraConfig, CameraError, CameraEstimator, CameraOutput, DetectOutcome,
    DetectorConfig, Subject, TagDetector, UavEstimate, UavTruth, UgvTruth,
};
use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;

const RATE: f64 = 30.0;

fn frame_ns(k: usize) -> u64 {
    (k as f64 * 1e9 / RATE).round() as u64
}

fn noiseless() -> CameraConfig {
    let mut c = CameraConfig::default();
    c.detector.position_std_m = [0.0; 3];
    c.detector.orientation_std_rad = 0.0;
    c
}

fn targets(out: &[CameraOutput]) -> Vec<UavEstimate> {
    out.iter()
        .filter_map(|o| match o {
            CameraOutput::Target(t) => Some(t.clone()),
            _ => None,
        })
        .collect()
}

fn agents(out: &[CameraOutput]) -> Vec<AgentEstimate> {
    out.iter()
        .filter_map(|o| match o {
            CameraOutput::Agent(a) => Some(a.clone()),
            _ => None,
        })
        .collect()
}

/// A UAV on a circle (radius `r`, speed `v`, altitude 2 m, yaw unrelated to its motion) and
/// a UGV driving its own circle: the truth at time `t`.
fn scene(t: f64, v: f64, r: f64) -> (UavTruth, [f64; 3]) {
    let a = v / r * t;
    let uav = UavTruth {
        position_m: [r * a.cos(), r * a.sin(), 2.0],
        rpy_rad: [0.02, -0.03, 0.7 * t],
    };
    let th = 0.4 * t - 1.0;
    let ugv = [1.0 + 1.5 * th.sin(), -1.5 * th.cos(), th];
    (uav, ugv)
}

fn run(cfg: CameraConfig, seed: u64, frames: usize) -> Vec<(u64, Vec<CameraOutput>)> {
    let mut est = CameraEstimator::new(cfg, seed).unwrap();
    (0..frames)
        .map(|k| {
            let t = k as f64 / RATE;
            let (uav, g) = scene(t, 1.0, 2.0);
            let ugv = UgvTruth {
                robot_id: "r1",
                x_m: g[0],
                y_m: g[1],
                yaw_rad: g[2],
            };
            (frame_ns(k), est.observe(frame_ns(k), &uav, &[ugv]).unwrap())
        })
        .collect()
}

proptest! {
    /// world → camera → world is the identity, for any camera and tag pose.
    #[test]
    fn camera_frame_round_trip_is_identity(
        c in prop::array::uniform3(-20.0..20.0f64), crpy in prop::array::uniform3(-PI..PI),
        p in prop::array::uniform3(-20.0..20.0f64), rpy in prop::array::uniform3(-PI..PI),
    ) {
        let cam = isometry_from_rpy(c, crpy);
        let tag = isometry_from_rpy(p, rpy);
        let back = world_from_tag(&cam, &camera_from_tag(&cam, &tag));
        prop_assert!((back.translation.vector - tag.translation.vector).norm() < 1e-12 * 40.0);
        prop_assert!(back.rotation.angle_to(&tag.rotation) < 1e-9);
    }
}

/// The default camera, at (2, −3.5, 7.5) looking through (2, 1.5, 0): a tag 1 m along world x
/// from that point is at (1, 0, √(5² + 7.5²)) in the optical frame (x right, y down, z
/// forward), and its yaw comes back unchanged.
#[test]
fn default_camera_geometry() {
    let cam = CameraConfig::default().world_from_camera.isometry();
    let tag = isometry_from_planar(3.0, 1.5, 2.5);
    let c = camera_from_tag(&cam, &tag);
    let range = (25.0f64 + 56.25).sqrt();
    assert!((c.translation.vector - Vector3::new(1.0, 0.0, range)).norm() < 1e-12);
    assert!((yaw_of(&world_from_tag(&cam, &c).rotation) - 2.5).abs() < 1e-12);
}

/// The detector's errors have the configured statistics in the camera frame, and their
/// world-frame covariance is the one the estimator gives its filters (`R_WC·Σ_C·R_WCᵀ`).
#[test]
fn detector_noise_has_the_configured_covariance() {
    let mut cfg = CameraConfig::default();
    cfg.world_from_camera.position_m = [4.0, -3.0, 6.0];
    cfg.world_from_camera.rpy_rad = [2.6, 0.3, 0.8]; // tilted, still looking down-ish
    cfg.detector.position_std_m = [0.02, 0.01, 0.05];
    cfg.detector.orientation_std_rad = 0.03;
    let cam = cfg.world_from_camera.isometry();
    let mut det = TagDetector::new(&cfg.detector, cam, 1).unwrap();
    let tag = isometry_from_planar(1.0, 1.0, 0.3);
    let truth_c = camera_from_tag(&cam, &tag);
    let n = 6000;
    for k in 0..n {
        assert_eq!(
            det.detect(k as u64, Subject::Uav, &tag),
            DetectOutcome::Queued
        );
    }
    let d = det.release(u64::MAX);
    assert_eq!(d.len(), n);
    let mut cov_c = Matrix3::zeros();
    let mut cov_w = Matrix3::zeros();
    let mut yaw_var = 0.0;
    for m in &d {
        let ec = m.camera_from_tag.translation.vector - truth_c.translation.vector;
        let ew = m.world_from_tag.translation.vector - tag.translation.vector;
        cov_c += ec * ec.transpose() / n as f64;
        cov_w += ew * ew.transpose() / n as f64;
        yaw_var += (yaw_of(&m.world_from_tag.rotation) - 0.3).powi(2) / n as f64;
    }
    for (i, s) in cfg.detector.position_std_m.iter().enumerate() {
        assert!(
            (cov_c[(i, i)].sqrt() / s - 1.0).abs() < 0.05,
            "axis {i}: {}",
            cov_c[(i, i)].sqrt()
        );
    }
    let est = CameraEstimator::new(cfg.clone(), 1).unwrap();
    let (r_uav, r_ugv) = est.measurement_covariances();
    let floor = cfg.uav_filter.min_position_std_m.powi(2);
    let expect = r_uav - Matrix3::identity() * floor;
    let scale = 0.05 * 0.05;
    assert!(
        (cov_w - expect).abs().max() < 0.06 * scale,
        "{cov_w} vs {expect}"
    );
    // Yaw of a flat tag: variance of the rotation noise (small tilts barely change it).
    let yaw_expect = r_ugv[(2, 2)] - cfg.ugv_filter.min_yaw_std_rad.powi(2);
    assert!(
        (yaw_var / yaw_expect - 1.0).abs() < 0.1,
        "{yaw_var} vs {yaw_expect}"
    );
}

/// No noise: the estimates equal the truth (positions exactly once the filters have converged
/// on motions their models describe exactly: the UAV flying straight, the UGV on a circle).
#[test]
fn zero_noise_estimates_match_truth() {
    let mut est = CameraEstimator::new(noiseless(), 0).unwrap();
    let (vx, vy, vz) = (0.6, -0.8, 0.1);
    for k in 0..300 {
        let t = k as f64 / RATE;
        let uav = UavTruth {
            position_m: [vx * t, 1.0 + vy * t, 1.5 + vz * t],
            rpy_rad: [0.1, 0.0, 2.0],
        };
        let th = -2.5 + 0.7 * t;
        let (gx, gy) = (0.4 / 0.7 * th.sin(), -0.4 / 0.7 * th.cos());
        let ugv = UgvTruth {
            robot_id: "ddr",
            x_m: gx,
            y_m: gy,
            yaw_rad: th.sin().atan2(th.cos()),
        };
        let out = est.observe(frame_ns(k), &uav, &[ugv]).unwrap();
        assert_eq!(out.len(), 2);
        let tg = &targets(&out)[0];
        let ag = &agents(&out)[0];
        assert_eq!(tg.stamp_ns, frame_ns(k));
        assert_eq!(ag.stamp_ns, frame_ns(k));
        if t > 5.0 {
            assert!(tg.valid);
            assert!((tg.x_m - uav.position_m[0]).abs() < 1e-6);
            assert!((tg.y_m - uav.position_m[1]).abs() < 1e-6);
            assert!((tg.z_m - uav.position_m[2]).abs() < 1e-6);
            assert!((tg.v_mps - 1.0).abs() < 1e-6);
            assert!((tg.theta_rad - vy.atan2(vx)).abs() < 1e-6);
            assert!(tg.omega_radps.abs() < 1e-6);
            assert!((ag.x_m - gx).abs() < 1e-6 && (ag.y_m - gy).abs() < 1e-6);
            assert!(
                (ag.yaw_rad - th).abs() < 1e-6,
                "unwrapped yaw {} vs {th}",
                ag.yaw_rad
            );
            assert!((ag.vx_mps - 0.4 * th.cos()).abs() < 1e-5);
            assert!((ag.vy_mps - 0.4 * th.sin()).abs() < 1e-5);
        }
    }
    assert_eq!(est.stats().filter_rejections, 0);
}

/// A circle flown at constant speed, default camera noise: after the transient the projected
/// v_t and ω_t average to v and v/R, θ_t follows the heading (lagging, never jumping by 2π),
/// and the agent's estimate stays near its truth.
#[test]
fn circle_with_default_noise() {
    let (v, r) = (1.0, 2.0);
    let out = run(CameraConfig::default(), 21, 900);
    let (mut sv, mut sw, mut n) = (0.0, 0.0, 0.0);
    let mut prev_theta: Option<f64> = None;
    let mut branch = None;
    for (k, (_, o)) in out.iter().enumerate() {
        let t = k as f64 / RATE;
        let tg = &targets(o)[0];
        if let Some(p) = prev_theta {
            assert!((tg.theta_rad - p).abs() < 1.0, "θ_t jumped at frame {k}");
        }
        if tg.valid {
            prev_theta = Some(tg.theta_rad);
        }
        let (_, g) = scene(t, v, r);
        let ag = &agents(o)[0];
        assert!(
            (ag.x_m - g[0]).hypot(ag.y_m - g[1]) < 0.05,
            "agent position at {t}"
        );
        if t > 5.0 {
            assert!(tg.valid);
            let heading = v / r * t + PI / 2.0;
            // θ_t is unwrapped from its first (noisy) heading, so it may sit on another 2π
            // branch than `heading`, but on one branch for good (no 2π steps).
            let turns = ((heading - tg.theta_rad) / (2.0 * PI)).round();
            assert_eq!(
                turns,
                *branch.get_or_insert(turns),
                "θ_t changed branch at {t}"
            );
            let lag = heading - tg.theta_rad - 2.0 * PI * turns;
            assert!(lag.abs() < 0.5, "θ_t lag {lag} at {t}");
            assert!(
                (ag.yaw_rad - g[2]).abs() < 0.05,
                "agent yaw {} vs {}",
                ag.yaw_rad,
                g[2]
            );
            sv += tg.v_mps;
            sw += tg.omega_radps;
            n += 1.0;
        }
    }
    assert!((sv / n - v).abs() < 0.02 * v, "mean v_t {}", sv / n);
    assert!((sw / n - v / r).abs() < 0.05 * v / r, "mean ω_t {}", sw / n);
}

#[test]
fn dropout_probability_one_gives_nothing() {
    let mut cfg = CameraConfig::default();
    cfg.detector.dropout_probability = 1.0;
    let mut est = CameraEstimator::new(cfg, 4).unwrap();
    for k in 0..300 {
        let (uav, g) = scene(k as f64 / RATE, 1.0, 2.0);
        let ugvs = [
            UgvTruth {
                robot_id: "a",
                x_m: g[0],
                y_m: g[1],
                yaw_rad: g[2],
            },
            UgvTruth {
                robot_id: "b",
                x_m: -g[0],
                y_m: g[1],
                yaw_rad: 0.0,
            },
        ];
        assert!(est.observe(frame_ns(k), &uav, &ugvs).unwrap().is_empty());
    }
    let s = est.stats();
    assert_eq!(
        (s.frames, s.dropped, s.detections, s.outputs),
        (300, 900, 0, 0)
    );
    assert!(!est.uav_filter().is_initialized());
    assert!(est.ugv_filter("a").is_none());
}

/// A partial dropout loses about the configured share of detections (binomial, 5σ).
#[test]
fn dropout_fraction_matches_probability() {
    let mut cfg = CameraConfig::default();
    cfg.detector.dropout_probability = 0.3;
    let out = run(cfg, 8, 1500);
    let got: usize = out.iter().map(|(_, o)| o.len()).sum();
    let n = 3000.0;
    let frac = got as f64 / n;
    let sigma = (0.3 * 0.7 / n).sqrt();
    assert!((frac - 0.7).abs() < 5.0 * sigma, "kept {frac}");
}

/// Latency delays availability only: the same estimates come out, each at the first frame at
/// least `latency` after it was taken.
#[test]
fn latency_delays_availability() {
    let base = run(CameraConfig::default(), 13, 200);
    let mut cfg = CameraConfig::default();
    cfg.detector.latency_s = 0.11;
    let latency_ns = 110_000_000;
    let late = run(cfg, 13, 200);
    let flat = |r: &[(u64, Vec<CameraOutput>)]| -> Vec<(u64, CameraOutput)> {
        r.iter()
            .flat_map(|(t, o)| o.iter().map(move |x| (*t, x.clone())))
            .collect()
    };
    let (b, l) = (flat(&base), flat(&late));
    // Frames 0..=3 are within 0.11 s of nothing older: nothing is released before frame 4.
    assert!(late[..4].iter().all(|(_, o)| o.is_empty()));
    assert!(!late[4].1.is_empty());
    assert_eq!(
        l.len(),
        b.len() - 2 * 4,
        "the last 4 frames are still pending"
    );
    let period = frame_ns(1);
    for ((_, eb), (t_release, el)) in b.iter().zip(&l) {
        assert_eq!(eb, el, "latency changed an estimate");
        let stamp = match el {
            CameraOutput::Target(t) => t.stamp_ns,
            CameraOutput::Agent(a) => a.stamp_ns,
        };
        assert!(stamp + latency_ns <= *t_release && *t_release < stamp + latency_ns + period);
    }
}

#[test]
fn same_seed_same_run_other_seed_other_run() {
    let a = run(CameraConfig::default(), 99, 120);
    let b = run(CameraConfig::default(), 99, 120);
    let c = run(CameraConfig::default(), 100, 120);
    assert_eq!(a, b);
    assert_ne!(a, c);
}

/// A NaN truth is skipped and counted; the filter of that robot is not corrupted.
#[test]
fn nonfinite_truth_is_skipped() {
    let mut est = CameraEstimator::new(CameraConfig::default(), 2).unwrap();
    for k in 0..300 {
        let t = k as f64 / RATE;
        let (uav, g) = scene(t, 1.0, 2.0);
        let bad = (100..110).contains(&k);
        let x = if bad { f64::NAN } else { g[0] };
        let ugv = UgvTruth {
            robot_id: "r1",
            x_m: x,
            y_m: g[1],
            yaw_rad: g[2],
        };
        let out = est.observe(frame_ns(k), &uav, &[ugv]).unwrap();
        assert_eq!(agents(&out).len(), usize::from(!bad));
        assert_eq!(targets(&out).len(), 1);
        if let Some(a) = agents(&out).first() {
            assert!((a.x_m - g[0]).hypot(a.y_m - g[1]) < 0.05);
        }
    }
    assert_eq!(est.stats().nonfinite_inputs, 10);
}

#[test]
fn time_going_back_is_an_error() {
    let mut est = CameraEstimator::new(CameraConfig::default(), 2).unwrap();
    let (uav, _) = scene(0.0, 1.0, 2.0);
    est.observe(1_000_000_000, &uav, &[]).unwrap();
    assert!(matches!(
        est.observe(999_999_999, &uav, &[]),
        Err(CameraError::TimeWentBack { .. })
    ));
    // Same time again is allowed (a repeated frame).
    assert_eq!(est.observe(1_000_000_000, &uav, &[]).unwrap().len(), 1);
}

/// Several robots get their own filters and their own estimates.
#[test]
fn robots_are_tracked_separately() {
    let mut est = CameraEstimator::new(CameraConfig::default(), 6).unwrap();
    for k in 0..150 {
        let t = k as f64 / RATE;
        let (uav, _) = scene(t, 1.0, 2.0);
        let ugvs = [
            UgvTruth {
                robot_id: "left",
                x_m: -3.0 + 0.5 * t,
                y_m: 1.0,
                yaw_rad: 0.0,
            },
            UgvTruth {
                robot_id: "right",
                x_m: 3.0,
                y_m: 2.0 - 0.3 * t,
                yaw_rad: -PI / 2.0,
            },
        ];
        let out = est.observe(frame_ns(k), &uav, &ugvs).unwrap();
        let a = agents(&out);
        assert_eq!(a.len(), 2);
        assert_eq!(
            (a[0].robot_id.as_str(), a[1].robot_id.as_str()),
            ("left", "right")
        );
        if t > 3.0 {
            // ~5σ of the default speed noise (≈ 0.05 m/s).
            assert!(
                (a[0].vx_mps - 0.5).abs() < 0.25 && a[0].vy_mps.abs() < 0.25,
                "{:?}",
                a[0]
            );
            assert!(
                (a[1].vy_mps + 0.3).abs() < 0.25 && a[1].vx_mps.abs() < 0.25,
                "{:?}",
                a[1]
            );
        }
    }
    assert_eq!(est.ugv_filter("left").unwrap().updates(), 150);
}

#[test]
fn a_target_behind_the_camera_is_not_seen() {
    let mut est = CameraEstimator::new(CameraConfig::default(), 6).unwrap();
    let uav = UavTruth {
        position_m: [0.0, 0.0, 12.0],
        rpy_rad: [0.0; 3],
    };
    assert!(est.observe(0, &uav, &[]).unwrap().is_empty());
    assert_eq!(est.stats().out_of_view, 1);
}

#[test]
fn config_serde_defaults_and_unknown_fields() {
    let d = CameraConfig::default();
    let json = serde_json::to_string(&d).unwrap();
    assert_eq!(serde_json::from_str::<CameraConfig>(&json).unwrap(), d);
    // Partial configs take the documented defaults for the rest.
    let p: CameraConfig =
        serde_json::from_str(r#"{"rate_hz": 60, "detector": {"latency_s": 0.05}}"#).unwrap();
    assert_eq!(p.rate_hz, 60.0);
    assert_eq!(p.detector.latency_s, 0.05);
    assert_eq!(
        p.detector.position_std_m,
        DetectorConfig::default().position_std_m
    );
    assert_eq!(p.projection, d.projection);
    assert!(serde_json::from_str::<CameraConfig>(r#"{"rate": 60}"#).is_err());
    assert!(serde_json::from_str::<CameraConfig>(r#"{"detector": {"latency": 1}}"#).is_err());
}

#[test]
fn bad_configs_are_refused() {
    let bad: [fn(&mut CameraConfig); 6] = [
        |c| c.rate_hz = 0.0,
        |c| c.projection.cutoff_hz = 15.0, // Nyquist of 30 Hz
        |c| c.detector.dropout_probability = 1.5,
        |c| c.detector.latency_s = -0.1,
        |c| c.world_from_camera.position_m[1] = f64::NAN,
        |c| c.detector.position_std_m[2] = -0.01,
    ];
    for (i, f) in bad.iter().enumerate() {
        let mut c = CameraConfig::default();
        f(&mut c);
        assert!(
            matches!(
                CameraEstimator::new(c, 0),
                Err(CameraError::InvalidConfig { .. })
            ),
            "case {i}"
        );
    }
}
