//! Shared generators for the integration tests (seeded, small).

use atoc_gp::{FitConfig, GpConfig, Hyperparams, InducingSelection, Solver};
use faer::{Mat, Side};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn normal(r: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - r.random::<f64>();
    let u2: f64 = r.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// `n` rows of `d` uniform inputs in `[lo, hi)`, row-major.
pub fn inputs(n: usize, d: usize, lo: f64, hi: f64, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    (0..n * d).map(|_| r.random_range(lo..hi)).collect()
}

/// A smooth function of up to 6 inputs.
pub fn smooth(x: &[f64]) -> f64 {
    let g = |k: usize| x.get(k).copied().unwrap_or(0.0);
    g(0).sin() + 0.5 * (1.5 * g(1)).cos() + 0.25 * g(2) * g(2) - 0.3 * g(3)
        + 0.2 * (g(4) * g(5)).sin()
}

pub fn targets(x: &[f64], d: usize, noise: f64, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    x.chunks_exact(d)
        .map(|row| smooth(row) + noise * normal(&mut r))
        .collect()
}

/// Dense covariance (without noise) from the reference scalar kernel.
pub fn cov_matrix(a: &[f64], b: &[f64], d: usize, h: &Hyperparams) -> Mat<f64> {
    let (na, nb) = (a.len() / d, b.len() / d);
    Mat::from_fn(na, nb, |i, j| {
        h.covariance(&a[i * d..(i + 1) * d], &b[j * d..(j + 1) * d])
    })
}

/// A draw of `f + ε` from the GP prior at `x`, by Cholesky of `K`.
pub fn gp_draw(x: &[f64], d: usize, h: &Hyperparams, seed: u64) -> Vec<f64> {
    let n = x.len() / d;
    let mut k = cov_matrix(x, x, d, h);
    for i in 0..n {
        k[(i, i)] += 1e-10;
    }
    let l = k
        .llt(Side::Lower)
        .expect("prior covariance is positive definite");
    let l = l.L();
    let mut r = rng(seed);
    let z: Vec<f64> = (0..n).map(|_| normal(&mut r)).collect();
    (0..n)
        .map(|i| (0..=i).map(|j| l[(i, j)] * z[j]).sum::<f64>() + h.noise_std * normal(&mut r))
        .collect()
}

pub fn config(solver: Solver) -> GpConfig {
    GpConfig {
        solver,
        fit: FitConfig {
            subset_size: 400,
            ..FitConfig::default()
        },
        variance: true,
        ..GpConfig::default()
    }
}

pub fn cholesky() -> GpConfig {
    config(Solver::Cholesky)
}

pub fn iterative(m: usize) -> GpConfig {
    config(Solver::Iterative {
        inducing: m,
        selection: InducingSelection::KMeans { iterations: 5 },
        rel_tol: 1e-10,
        max_iter: 1000,
    })
}

pub fn sparse(m: usize) -> GpConfig {
    config(Solver::Sparse {
        inducing: m,
        selection: InducingSelection::KMeans { iterations: 5 },
    })
}
