//! Fixtures shared by the allocator's tests.
#![allow(dead_code)] // each test binary uses its own subset

use atoc_allocator::{Generator, Sample, Split};
use atoc_gp::{FitConfig, GpConfig, Solver};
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
