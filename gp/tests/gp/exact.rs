//! The exact GP against closed forms and independent computations.
#![allow(clippy::needless_range_loop)]

use crate::common::*;
use atoc_gp::{GpError, GpModel, Hyperparams, PredictWorkspace, log_marginal_likelihood};
use faer::{Mat, Side};
use proptest::prelude::*;

/// LML by eigendecomposition `K = U Λ Uᵀ`: `−½ Σ (uᵢᵀy)²/λᵢ − ½ Σ ln λᵢ − (n/2) ln 2π`.
fn lml_eigen(x: &[f64], d: usize, y: &[f64], h: &Hyperparams) -> f64 {
    let n = y.len();
    let mut k = cov_matrix(x, x, d, h);
    for i in 0..n {
        k[(i, i)] += h.noise_std * h.noise_std;
    }
    let eig = k.self_adjoint_eigen(Side::Lower).unwrap();
    let (u, s) = (eig.U(), eig.S().column_vector());
    let mut v = -0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    for i in 0..n {
        let c: f64 = (0..n).map(|j| u[(j, i)] * y[j]).sum();
        v -= 0.5 * c * c / s[i] + 0.5 * s[i].ln();
    }
    v
}

#[test]
fn lml_matches_eigendecomposition() {
    let d = 3;
    for (seed, n) in [(1u64, 25usize), (2, 60), (3, 90)] {
        let x = inputs(n, d, -2.0, 2.0, seed);
        let y = targets(&x, d, 0.1, seed + 10);
        let h = Hyperparams {
            length_scales: vec![0.8, 1.5, 3.0],
            signal_std: 1.2,
            noise_std: 0.15,
        };
        let (v, _) = log_marginal_likelihood(&x, d, &y, &h).unwrap();
        let want = lml_eigen(&x, d, &y, &h);
        assert!((v - want).abs() < 1e-9 * n as f64, "n={n}: {v} vs {want}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn lml_gradient_matches_finite_differences(
        seed in 0u64..1000,
        l0 in 0.3f64..3.0, l1 in 0.3f64..3.0, sf in 0.3f64..2.0, sn in 0.05f64..0.5,
    ) {
        let (n, d) = (30, 2);
        let x = inputs(n, d, -2.0, 2.0, seed);
        let y = targets(&x, d, 0.1, seed + 1);
        let h = Hyperparams { length_scales: vec![l0, l1], signal_std: sf, noise_std: sn };
        let (_, g) = log_marginal_likelihood(&x, d, &y, &h).unwrap();
        // Central differences in the log parameters [ln l0, ln l1, ln σ_f, ln σ_n].
        let eps = 1e-5;
        for k in 0..4 {
            let at = |delta: f64| {
                let mut h2 = h.clone();
                let f = (delta).exp();
                match k {
                    0 | 1 => h2.length_scales[k] *= f,
                    2 => h2.signal_std *= f,
                    _ => h2.noise_std *= f,
                }
                log_marginal_likelihood(&x, d, &y, &h2).unwrap().0
            };
            let fd = (at(eps) - at(-eps)) / (2.0 * eps);
            prop_assert!((fd - g[k]).abs() < 1e-5 * (1.0 + fd.abs()), "k={} fd {} analytic {}", k, fd, g[k]);
        }
    }
}

#[test]
fn recovers_smooth_function_1d() {
    let n = 40;
    let x: Vec<f64> = (0..n)
        .map(|i| -3.0 + 6.0 * i as f64 / (n - 1) as f64)
        .collect();
    let y: Vec<f64> = x.iter().map(|v| v.sin()).collect();
    let model = GpModel::fit(&x, 1, &y, &cholesky()).unwrap();
    let mut ws = PredictWorkspace::for_model(&model);
    let mut worst: f64 = 0.0;
    for i in 0..200 {
        let t = -2.9 + 5.8 * i as f64 / 199.0;
        worst = worst.max((model.predict_mean(&[t], &mut ws).unwrap() - t.sin()).abs());
    }
    assert!(worst < 5e-3, "max error {worst}");
}

#[test]
fn recovers_smooth_function_multid() {
    let (n, d) = (300, 3);
    let x = inputs(n, d, -2.0, 2.0, 5);
    let y = targets(&x, d, 0.02, 6);
    let model = GpModel::fit(&x, d, &y, &cholesky()).unwrap();
    let xt = inputs(200, d, -1.8, 1.8, 7);
    let mut ws = PredictWorkspace::new();
    let mse: f64 = xt
        .chunks_exact(d)
        .map(|r| (model.predict_mean(r, &mut ws).unwrap() - smooth(r)).powi(2))
        .sum::<f64>()
        / 200.0;
    let var_y: f64 = {
        let m = y.iter().sum::<f64>() / n as f64;
        y.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n as f64
    };
    assert!(mse < 1e-3 * var_y, "mse {mse}, var(y) {var_y}");
}

/// Thesis Fig. 7.5: data drawn from a GP with (l, σ_f, σ_n) = (1, 1, 0.1).
#[test]
fn recovers_generating_hyperparameters() {
    let truth = Hyperparams::isotropic(1, 1.0, 1.0, 0.1);
    for seed in [11u64, 12, 13] {
        let n = 300;
        let x = inputs(n, 1, -15.0, 15.0, seed);
        let y = gp_draw(&x, 1, &truth, seed + 100);
        let model = GpModel::fit(&x, 1, &y, &cholesky()).unwrap();
        let h = model.hyperparams_original_units();
        let rel = |a: f64, b: f64| (a - b).abs() / b;
        assert!(rel(h.length_scales[0], 1.0) < 0.2, "seed {seed}: {h:?}");
        assert!(rel(h.signal_std, 1.0) < 0.35, "seed {seed}: {h:?}");
        assert!(rel(h.noise_std, 0.1) < 0.25, "seed {seed}: {h:?}");
        // The maximizer beats the generating values on the same data.
        let fitted = log_marginal_likelihood(&x, 1, &y, &h).unwrap().0;
        let at_truth = log_marginal_likelihood(&x, 1, &y, &truth).unwrap().0;
        assert!(
            fitted >= at_truth - 1e-6,
            "seed {seed}: {fitted} < {at_truth}"
        );
    }
}

/// Mean and variance against 7.1.5 evaluated with an eigendecomposition of `K + σ²I`.
#[test]
fn predictions_match_posterior_formula() {
    let (n, d) = (80, 2);
    let x = inputs(n, d, -2.0, 2.0, 21);
    let y = targets(&x, d, 0.1, 22);
    let h = Hyperparams {
        length_scales: vec![0.9, 1.4],
        signal_std: 1.1,
        noise_std: 0.12,
    };
    let mut cfg = cholesky();
    cfg.standardize = false;
    let model = GpModel::fit_with_hyperparams(&x, d, &y, &h, &cfg).unwrap();
    let mut k = cov_matrix(&x, &x, d, &h);
    for i in 0..n {
        k[(i, i)] += h.noise_std * h.noise_std;
    }
    let eig = k.self_adjoint_eigen(Side::Lower).unwrap();
    let (u, s) = (eig.U(), eig.S().column_vector());
    // K⁻¹ = U Λ⁻¹ Uᵀ.
    let kinv = Mat::from_fn(n, n, |i, j| {
        (0..n).map(|a| u[(i, a)] * u[(j, a)] / s[a]).sum::<f64>()
    });
    let mut ws = PredictWorkspace::new();
    for q in inputs(30, d, -3.0, 3.0, 23).chunks_exact(d) {
        let ks: Vec<f64> = x.chunks_exact(d).map(|r| h.covariance(q, r)).collect();
        let kiy: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| kinv[(i, j)] * y[j]).sum())
            .collect();
        let mean: f64 = ks.iter().zip(&kiy).map(|(a, b)| a * b).sum();
        let quad: f64 = (0..n)
            .map(|i| (0..n).map(|j| ks[i] * kinv[(i, j)] * ks[j]).sum::<f64>())
            .sum();
        let var = h.signal_std.powi(2) - quad;
        let p = model.predict(q, &mut ws).unwrap();
        assert!((p.mean - mean).abs() < 1e-8, "{} vs {mean}", p.mean);
        assert!((p.variance - var).abs() < 1e-8, "{} vs {var}", p.variance);
        assert_eq!(model.predict_mean(q, &mut ws).unwrap(), p.mean);
    }
}

#[test]
fn far_from_data_returns_to_prior() {
    let (n, d) = (100, 2);
    let x = inputs(n, d, -1.0, 1.0, 31);
    let y: Vec<f64> = targets(&x, d, 0.05, 32)
        .iter()
        .map(|v| 10.0 + 3.0 * v)
        .collect();
    let ymean = y.iter().sum::<f64>() / n as f64;
    for cfg in [cholesky(), sparse(30)] {
        let model = GpModel::fit(&x, d, &y, &cfg).unwrap();
        let mut ws = PredictWorkspace::new();
        let p = model.predict(&[80.0, -60.0], &mut ws).unwrap();
        assert!(
            (p.mean - ymean).abs() < 1e-9 * ymean.abs(),
            "{} vs {ymean}",
            p.mean
        );
        assert!((p.variance - model.prior_variance()).abs() < 1e-9 * model.prior_variance());
        // Near the data the posterior is informative.
        let near = model.predict(&x[..d], &mut ws).unwrap();
        assert!(near.variance < 0.1 * model.prior_variance());
    }
    let model = GpModel::fit(&x, d, &y, &iterative(30)).unwrap();
    let m = model
        .predict_mean(&[1e3, 1e3], &mut PredictWorkspace::new())
        .unwrap();
    assert!((m - ymean).abs() < 1e-9 * ymean.abs());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn predictive_variance_is_within_prior(q0 in -4.0f64..4.0, q1 in -4.0f64..4.0) {
        use std::sync::OnceLock;
        static MODELS: OnceLock<Vec<GpModel>> = OnceLock::new();
        let models = MODELS.get_or_init(|| {
            let x = inputs(120, 2, -2.0, 2.0, 41);
            let y = targets(&x, 2, 0.1, 42);
            vec![
                GpModel::fit(&x, 2, &y, &cholesky()).unwrap(),
                GpModel::fit(&x, 2, &y, &sparse(25)).unwrap(),
                GpModel::fit(&x, 2, &y, &iterative(25)).unwrap(),
            ]
        });
        let mut ws = PredictWorkspace::new();
        for m in models {
            let p = m.predict(&[q0, q1], &mut ws).unwrap();
            prop_assert!(p.variance >= 0.0);
            prop_assert!(p.variance <= m.prior_variance() * (1.0 + 1e-12), "{} > {}", p.variance, m.prior_variance());
        }
    }
}

#[test]
fn noise_floor_holds_on_noise_free_data() {
    let x: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
    let y: Vec<f64> = x.iter().map(|v| (2.0 * v).cos()).collect();
    let mut cfg = cholesky();
    cfg.fit.noise_floor = 0.03;
    let model = GpModel::fit(&x, 1, &y, &cfg).unwrap();
    assert!(model.hyperparams().noise_std >= 0.03 * (1.0 - 1e-12));
    assert!(
        model.hyperparams().noise_std < 0.05,
        "{:?}",
        model.hyperparams()
    );
}

#[test]
fn variance_unavailable_is_typed() {
    let x = inputs(30, 1, -1.0, 1.0, 51);
    let y = targets(&x, 1, 0.1, 52);
    let mut cfg = cholesky();
    cfg.variance = false;
    let model = GpModel::fit(&x, 1, &y, &cfg).unwrap();
    assert!(!model.has_variance());
    assert!(matches!(
        model.predict(&[0.0], &mut PredictWorkspace::new()),
        Err(GpError::VarianceUnavailable(_))
    ));
    assert!(
        model
            .predict_mean(&[0.0], &mut PredictWorkspace::new())
            .is_ok()
    );
}
