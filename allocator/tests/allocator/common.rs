//! Fixtures shared by the allocator's tests.

use std::time::Instant;

use atoc_allocator::generate::{GenerateContext, GeneratorConfig};
use atoc_allocator::{Generator, Sample, Split};
use atoc_control::DdrParams;
use atoc_gp::{FitConfig, GpConfig, Solver};
use atoc_nmpc::{Clock, NmpcConfig, TargetState};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Features spread over the thesis set's typical ranges: ‖e_d‖², e_a in [0, 1), wheel
/// speeds in ±10 rad/s, v_t in ±0.5 m/s, ω_t in ±1 rad/s.
pub fn random_features(rng: &mut ChaCha8Rng) -> [f64; 6] {
    [
        rng.random_range(0.0..1.0),
        rng.random_range(0.0..1.0),
        rng.random_range(-10.0..10.0),
        rng.random_range(-10.0..10.0),
        rng.random_range(-0.5..0.5),
        rng.random_range(-1.0..1.0),
    ]
}

/// A sample that has only features and outputs (no state or target), for fits of known
/// functions of the features.
pub fn feature_sample(
    group: u32,
    split: Split,
    horizon: u16,
    features: [f64; 6],
    outputs: [f64; 3],
) -> Sample {
    Sample {
        group,
        generator: Generator::Random,
        split,
        horizon,
        step: 0,
        state: [0.0; 9],
        target: [0.0; 5],
        features,
        omega_dr_radps: outputs[0],
        omega_dl_radps: outputs[1],
        solve_time_s: outputs[2],
        iterations: 3,
        converged: true,
    }
}

/// An exact GP with a short hyperparameter search on `subset` points: small and fast.
pub fn tiny_gp(subset: usize, screen: usize, max_iter: usize) -> GpConfig {
    GpConfig {
        fit: FitConfig {
            subset_size: subset,
            restarts: 1,
            screen_size: screen,
            max_iter,
            ..FitConfig::default()
        },
        solver: Solver::Cholesky,
        ..GpConfig::default()
    }
}

/// Control period of the generation fixtures \[s\].
pub const TS_S: f64 = 0.04;

/// A straight line at 0.3 m/s, then an arc at (0.3 m/s, 0.8 rad/s), sampled every T_s.
pub fn trajectory() -> Vec<TargetState> {
    let mut out = Vec::new();
    let (v, w) = (0.3, 0.8);
    for k in 0..25 {
        out.push(TargetState {
            x_m: 0.5 + v * TS_S * f64::from(k),
            y_m: -0.2,
            theta_rad: 0.0,
            v_mps: v,
            omega_radps: 0.0,
        });
    }
    let start = *out.last().unwrap();
    for k in 1..=25 {
        let t = TS_S * f64::from(k);
        let th = w * t;
        out.push(TargetState {
            x_m: start.x_m + v / w * th.sin(),
            y_m: start.y_m + v / w * (1.0 - th.cos()),
            theta_rad: th,
            v_mps: v,
            omega_radps: w,
        });
    }
    out
}

/// A generation of 40 samples per horizon at N = 5 and 10, half of them educated.
pub fn small_cfg() -> GeneratorConfig {
    GeneratorConfig {
        seed: 7,
        horizons: vec![5, 10],
        samples_per_horizon: 40,
        validation_fraction: 0.25,
        educated_fraction: 0.5,
        ..GeneratorConfig::default()
    }
}

/// A progress callback that ignores the counts.
pub fn no_progress(_: u64) {}

/// The thesis robot and the default NMPC, no progress report.
pub fn ctx<'a>(
    traj: &'a [TargetState],
    clock: &'a (dyn Clock + Sync),
    workers: usize,
) -> GenerateContext<'a> {
    GenerateContext {
        ddr: DdrParams::thesis(),
        nmpc: NmpcConfig::default(),
        cpu_factor: 1.0,
        clock,
        trajectory: traj,
        workers,
        progress: &no_progress,
    }
}

/// Seconds since the call, as a solve clock.
pub fn wall_clock() -> impl Fn() -> f64 + Sync {
    let t0 = Instant::now();
    move || t0.elapsed().as_secs_f64()
}
