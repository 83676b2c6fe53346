//! Fit and prediction cost at the thesis's scale: n = 12024 training points, 6 inputs,
//! 12 GPs (4 horizons × 3 outputs), validation on 1336 points (thesis 7.1.1.3).
//!
//! Synthetic data: smooth functions of 6 inputs plus Gaussian noise, seeded.
//!
//! ```text
//! CARGO_TARGET_DIR=/work/target-gp cargo run --release -p atoc-gp --example scale [-- OPTIONS]
//!   --skip-cholesky      do not time the dense Cholesky of all n points
//!   --bank MODE          12-GP bank with: default | sparse1000 | iterative | both (default +
//!                        iterative, the default) | all | none
//!   --single-only        only the one-GP comparison
//! ```

use std::time::Instant;

use atoc_gp::{
    FitConfig, GpBank, GpConfig, GpKey, GpModel, GpOutput, Hyperparams, InducingSelection,
    PredictWorkspace, Solver,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N_TRAIN: usize = 12024;
const N_TEST: usize = 1336;
const DIM: usize = 6;
const HORIZONS: [u32; 4] = [10, 30, 60, 100];

fn normal(r: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - r.random::<f64>();
    let u2: f64 = r.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A random smooth function: a few sines of random projections plus a quadratic term.
struct Smooth {
    dirs: Vec<[f64; DIM]>,
    amps: Vec<f64>,
    phases: Vec<f64>,
    quad: [f64; DIM],
}

impl Smooth {
    fn new(r: &mut ChaCha8Rng, roughness: f64) -> Self {
        let k = 4;
        let dirs = (0..k)
            .map(|_| {
                let mut d = [0.0; DIM];
                d.iter_mut()
                    .for_each(|v| *v = roughness * normal(r) / (DIM as f64).sqrt());
                d
            })
            .collect();
        let amps = (0..k).map(|_| 0.5 + r.random::<f64>()).collect();
        let phases = (0..k)
            .map(|_| r.random::<f64>() * std::f64::consts::TAU)
            .collect();
        let mut quad = [0.0; DIM];
        quad.iter_mut().for_each(|v| *v = 0.2 * normal(r));
        Self {
            dirs,
            amps,
            phases,
            quad,
        }
    }

    fn eval(&self, x: &[f64]) -> f64 {
        let mut s = 0.0;
        for ((d, a), p) in self.dirs.iter().zip(&self.amps).zip(&self.phases) {
            let t: f64 = d.iter().zip(x).map(|(u, v)| u * v).sum();
            s += a * (t + p).sin();
        }
        s + self.quad.iter().zip(x).map(|(q, v)| q * v * v).sum::<f64>()
    }
}

struct Data {
    x: Vec<f64>,
    xt: Vec<f64>,
    /// Per key: noisy training targets, noise-free test targets, noise std.
    targets: Vec<(GpKey, Vec<f64>, Vec<f64>, f64)>,
}

fn data() -> Data {
    let mut r = ChaCha8Rng::seed_from_u64(2024);
    // Inputs: standard normal features (the GP standardizes them anyway).
    let x: Vec<f64> = (0..N_TRAIN * DIM).map(|_| normal(&mut r)).collect();
    let xt: Vec<f64> = (0..N_TEST * DIM).map(|_| normal(&mut r)).collect();
    let mut targets = Vec::new();
    for (h, &horizon) in HORIZONS.iter().enumerate() {
        for output in GpOutput::ALL {
            // Longer horizons: rougher functions and more noise (thesis Table 7.3 trend).
            let f = Smooth::new(&mut r, 0.8 + 0.3 * h as f64);
            let noise = 0.02 + 0.03 * h as f64;
            let y: Vec<f64> = x
                .chunks_exact(DIM)
                .map(|row| f.eval(row) + noise * normal(&mut r))
                .collect();
            let yt: Vec<f64> = xt.chunks_exact(DIM).map(|row| f.eval(row)).collect();
            targets.push((GpKey { horizon, output }, y, yt, noise));
        }
    }
    Data { x, xt, targets }
}

fn mse(model: &GpModel, xt: &[f64], yt: &[f64]) -> f64 {
    let mut ws = PredictWorkspace::for_model(model);
    xt.chunks_exact(DIM)
        .zip(yt)
        .map(|(q, y)| (model.predict_mean(q, &mut ws).unwrap() - y).powi(2))
        .sum::<f64>()
        / yt.len() as f64
}

/// Mean seconds per `predict_mean` over the test inputs (repeated).
fn predict_time(model: &GpModel, xt: &[f64]) -> f64 {
    let mut ws = PredictWorkspace::for_model(model);
    let mut sink = 0.0;
    let reps = 3;
    let t = Instant::now();
    for _ in 0..reps {
        for q in xt.chunks_exact(DIM) {
            sink += model.predict_mean(q, &mut ws).unwrap();
        }
    }
    let dt = t.elapsed().as_secs_f64() / (reps * N_TEST) as f64;
    std::hint::black_box(sink);
    dt
}

fn variance_time(model: &GpModel, xt: &[f64]) -> Option<f64> {
    if !model.has_variance() {
        return None;
    }
    let mut ws = PredictWorkspace::for_model(model);
    let t = Instant::now();
    let k = 200;
    for q in xt.chunks_exact(DIM).take(k) {
        std::hint::black_box(model.predict(q, &mut ws).unwrap());
    }
    Some(t.elapsed().as_secs_f64() / k as f64)
}

fn sparse(m: usize) -> Solver {
    Solver::Sparse {
        inducing: m,
        selection: InducingSelection::KMeans { iterations: 10 },
    }
}

fn iterative(m: usize) -> Solver {
    Solver::Iterative {
        inducing: m,
        selection: InducingSelection::KMeans { iterations: 10 },
        rel_tol: 1e-6,
        max_iter: 500,
    }
}

/// CPU seconds used by this process so far (user + system), from /proc (Linux only).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

fn single(d: &Data, skip_cholesky: bool) {
    // The hardest target (N = 100, rough, noisiest) and an easy one (N = 10).
    for which in [0usize, d.targets.len() - 1] {
        let (key, y, yt, noise) = &d.targets[which];
        println!(
            "\n== one GP: {key}, noise std {noise}, n = {N_TRAIN}, load {}",
            loadavg()
        );
        let cfg = GpConfig {
            solver: sparse(1000),
            ..GpConfig::default()
        };
        let t = Instant::now();
        let model = GpModel::fit(&d.x, DIM, y, &cfg).unwrap();
        let total = t.elapsed().as_secs_f64();
        let stats = model.report().hyper_fit.clone().unwrap();
        let h: Hyperparams = model.hyperparams().clone();
        println!(
            "fit with the default config (hyperparameters on {} pts + sparse m=2000): {total:.2} s; {} L-BFGS iterations, {} LML evaluations, start scores {:?}",
            stats.n_fit, stats.iterations, stats.evaluations, stats.start_scores
        );
        println!(
            "hyperparameters (standardized): l = {:?}, σ_f = {:.3}, σ_n = {:.4}",
            h.length_scales
                .iter()
                .map(|v| (v * 1000.0).round() / 1000.0)
                .collect::<Vec<_>>(),
            h.signal_std,
            h.noise_std
        );
        // Hyperparameter search alone.
        let t = Instant::now();
        let mut c1 = cfg.clone();
        c1.solver = sparse(1);
        GpModel::fit(&d.x, DIM, y, &c1).unwrap();
        println!(
            "  of which hyperparameter search ≈ {:.2} s",
            t.elapsed().as_secs_f64()
        );
        println!(
            "{:<26} {:>9} {:>12} {:>12} {:>11} {:>10}",
            "solver (given hyperparams)", "build s", "test MSE", "MSE/noise²", "mean µs", "var µs"
        );
        let mut solvers: Vec<(String, Solver)> = vec![
            ("sparse m=250".into(), sparse(250)),
            ("sparse m=500".into(), sparse(500)),
            ("sparse m=1000".into(), sparse(1000)),
            ("sparse m=2000".into(), sparse(2000)),
            ("iterative (PCG, m=500)".into(), iterative(500)),
            ("iterative (PCG, m=1000)".into(), iterative(1000)),
        ];
        if !skip_cholesky && which == 0 {
            solvers.push(("cholesky (dense n×n)".into(), Solver::Cholesky));
        }
        for (name, solver) in solvers {
            let c = GpConfig {
                solver,
                variance: !matches!(solver, Solver::Cholesky),
                fit: FitConfig {
                    threads: 2,
                    ..FitConfig::default()
                },
                ..GpConfig::default()
            };
            let t = Instant::now();
            let m = GpModel::fit_with_hyperparams(&d.x, DIM, y, &h, &c).unwrap();
            let build = t.elapsed().as_secs_f64();
            let e = mse(&m, &d.xt, yt);
            let pt = predict_time(&m, &d.xt);
            let vt = variance_time(&m, &d.xt)
                .map(|v| format!("{:.1}", v * 1e6))
                .unwrap_or_else(|| "-".into());
            let extra = if let Solver::Iterative { .. } = solver {
                format!(
                    "  ({} PCG iterations, residual {:.1e})",
                    m.report().solver_iterations,
                    m.report().solver_rel_residual
                )
            } else {
                String::new()
            };
            println!(
                "{name:<26} {build:>9.2} {e:>12.3e} {:>12.3} {:>11.2} {vt:>10}{extra}",
                e / (noise * noise),
                pt * 1e6
            );
        }
    }
}

fn bank(d: &Data, solver: Solver, label: &str) {
    println!(
        "\n== bank of 12 GPs, {label}, 2 workers, load {}",
        loadavg()
    );
    let targets: Vec<(GpKey, &[f64])> = d
        .targets
        .iter()
        .map(|(k, y, _, _)| (*k, y.as_slice()))
        .collect();
    let cfg = GpConfig {
        solver,
        variance: false,
        ..GpConfig::default()
    };
    let t = Instant::now();
    let cpu0 = cpu_seconds();
    let bank = GpBank::fit(&d.x, DIM, &targets, &cfg, 2).unwrap();
    let fit_s = t.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - cpu0;
    println!(
        "fit all 12: {fit_s:.1} s wall, {cpu:.1} s CPU (uncontended 2-core wall ≈ CPU/2 = {:.1} s)",
        cpu / 2.0
    );
    for (key, _, yt, noise) in &d.targets {
        let m = bank.get(*key).unwrap();
        let e = mse(m, &d.xt, yt);
        println!(
            "  {key:<24} test MSE {e:.3e} (noise² {:.1e}), σ_n fitted {:.4}, {} L-BFGS it, PCG it {}",
            noise * noise,
            m.hyperparams_original_units().noise_std,
            m.report().hyper_fit.as_ref().map_or(0, |s| s.iterations),
            m.report().solver_iterations
        );
    }
    let mut ws = bank.workspace();
    let mut out = vec![0.0; bank.len()];
    let reps = 4;
    let mut calls = Vec::with_capacity(reps * N_TEST);
    let t = Instant::now();
    for _ in 0..reps {
        for q in d.xt.chunks_exact(DIM) {
            let c = Instant::now();
            bank.predict_means(q, &mut ws, &mut out).unwrap();
            calls.push(c.elapsed().as_secs_f64());
            std::hint::black_box(&out);
        }
    }
    let per = t.elapsed().as_secs_f64() / (reps * N_TEST) as f64;
    calls.sort_by(f64::total_cmp);
    println!(
        "12 predictive means per control step: mean {:.1} µs, median {:.1} µs, min {:.1} µs, p99 {:.1} µs ({} calls)",
        per * 1e6,
        calls[calls.len() / 2] * 1e6,
        calls[0] * 1e6,
        calls[calls.len() * 99 / 100] * 1e6,
        calls.len()
    );
    let t = Instant::now();
    let bytes = bank.to_bytes();
    let ser = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let back = GpBank::from_bytes(&bytes).unwrap();
    let de = t.elapsed().as_secs_f64();
    assert_eq!(back.len(), 12);
    println!(
        "serialized bank: {:.1} MB, to_bytes {ser:.2} s, from_bytes {de:.2} s",
        bytes.len() as f64 / 1e6
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let has = |f: &str| args.iter().any(|a| a == f);
    let bank_mode = args
        .iter()
        .position(|a| a == "--bank")
        .and_then(|i| args.get(i + 1).cloned())
        .unwrap_or_else(|| "both".into());
    println!(
        "atoc-gp scale: n = {N_TRAIN}, d = {DIM}, test = {N_TEST}, SIMD path {:?}, load {}",
        atoc_gp::simd::Isa::detect(),
        loadavg()
    );
    let d = data();
    single(&d, has("--skip-cholesky"));
    if has("--single-only") {
        return;
    }
    println!("\ndefault solver: {:?}", Solver::default());
    if bank_mode == "default" || bank_mode == "both" || bank_mode == "all" {
        bank(
            &d,
            Solver::default(),
            "default solver: sparse (DTC, m = 2000, k-means)",
        );
    }
    if bank_mode == "sparse1000" || bank_mode == "all" {
        bank(&d, sparse(1000), "sparse (DTC, m = 1000, k-means)");
    }
    if bank_mode == "iterative" || bank_mode == "both" || bank_mode == "all" {
        bank(
            &d,
            iterative(1000),
            "iterative (PCG over all n, m = 1000 Nyström preconditioner)",
        );
    }
}
