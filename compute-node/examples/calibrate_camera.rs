//! Calibrates the fast camera model from the rendered camera and writes the fitted parameters
//! to `compute-node/calibration/rendered_camera.toml` (docs/camera.md). Also prints the render
//! and detection time per frame (p50/p99) at the configured resolution.
//!
//! ```text
//! cargo run --release -p atoc-compute-node --example calibrate_camera -- [--frames 4] [--out PATH] [--check]
//! ```
//! `--check` measures and prints without writing.

use std::f64::consts::PI;
use std::time::Instant;

use anyhow::Context;
use atoc_compute_node::camera::calibration::{self, CalibrationFile, CalibrationGeometry};
use atoc_compute_node::camera::frames::isometry_from_rpy;
use atoc_compute_node::camera::{CameraConfig, CameraKind};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The poses: the arena floor on a 0.5 m grid (robot tags at their height) and the quadrotor's
/// flight heights (0.5–2 m, tilted up to 0.15 rad), random yaw; seeded.
fn poses(cfg: &CameraConfig) -> Vec<Isometry3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut v = Vec::new();
    let h = cfg.rendered.tags.robot_tag_height_m;
    // The thesis scenario's region, x ∈ [0, 4.7], y ∈ [0, 3.1] m, with a 1 m margin.
    for i in 0..=14 {
        for j in 0..=10 {
            let (x, y) = (-1.0 + 0.5 * i as f64, -1.0 + 0.5 * j as f64);
            v.push(isometry_from_rpy(
                [x, y, h],
                [0.0, 0.0, rng.random_range(-PI..PI)],
            ));
            let z = rng.random_range(0.5..2.0);
            let tilt = [rng.random_range(-0.15..0.15), rng.random_range(-0.15..0.15)];
            v.push(isometry_from_rpy(
                [x, y, z],
                [tilt[0], tilt[1], rng.random_range(-PI..PI)],
            ));
        }
    }
    v
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut frames = 4usize;
    let mut out = std::path::PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/calibration/rendered_camera.toml"
    ));
    let mut check = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--frames" => frames = it.next().context("--frames N")?.parse()?,
            "--out" => out = it.next().context("--out PATH")?.into(),
            "--check" => check = true,
            other => anyhow::bail!("unknown argument {other:?}"),
        }
    }
    let cfg = CameraConfig {
        kind: CameraKind::Rendered,
        ..CameraConfig::default()
    };
    let poses = poses(&cfg);
    let start = Instant::now();
    let (samples, mut render_s, mut detect_s) =
        calibration::measure(&cfg, &poses, frames, 11, || start.elapsed().as_secs_f64())?;
    let d_ref = 8.0;
    let (detector, bins) = calibration::fit(&samples, d_ref, &cfg.detector, 1.0, 15.0);
    println!(
        "{} poses × {frames} frames at {}×{}: render p50 {:.1} ms p99 {:.1} ms; detect p50 {:.1} ms p99 {:.1} ms",
        poses.len(),
        cfg.rendered.intrinsics.width_px,
        cfg.rendered.intrinsics.height_px,
        1e3 * percentile(&mut render_s, 0.5),
        1e3 * percentile(&mut render_s, 0.99),
        1e3 * percentile(&mut detect_s, 0.5),
        1e3 * percentile(&mut detect_s, 0.99),
    );
    println!("fitted model: {detector:?}");
    println!("distance_m angle_deg frames detected lateral_rms_mm depth_rms_mm orient_rms_mrad");
    for b in &bins {
        println!(
            "{:>10.1} {:>9.0} {:>6} {:>8} {:>14.2} {:>12.2} {:>15.2}",
            b.distance_m,
            b.angle_deg,
            b.frames,
            b.detected,
            1e3 * b.lateral_rms_m,
            1e3 * b.depth_rms_m,
            1e3 * b.orientation_rms_rad
        );
    }
    if check {
        return Ok(());
    }
    let file = CalibrationFile {
        geometry: CalibrationGeometry {
            position_m: cfg.world_from_camera.position_m,
            rpy_rad: cfg.world_from_camera.rpy_rad,
            intrinsics: cfg.rendered.intrinsics.clone(),
            tag_size_m: cfg.rendered.tags.size_m,
        },
        detector,
        bin: bins,
    };
    let text = format!(
        "# The fast camera model fitted to the rendered camera (docs/camera.md). Written by\n\
         # `cargo run --release -p atoc-compute-node --example calibrate_camera`; do not edit.\n\
         # {} poses × {frames} frames; bins: distance (1 m) × angle to the tag normal (15°).\n\n{}",
        poses.len(),
        toml::to_string(&file)?
    );
    std::fs::write(&out, text).with_context(|| format!("writing {}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}
