//! The three solvers agree where theory says they must.
#![allow(clippy::needless_range_loop)]

use crate::common::*;
use atoc_gp::{GpConfig, GpModel, Hyperparams, ModelKind, PredictWorkspace};

fn fixed() -> Hyperparams {
    Hyperparams {
        length_scales: vec![0.9, 1.2, 1.6],
        signal_std: 1.0,
        noise_std: 0.08,
    }
}

fn fit(cfg: &GpConfig, x: &[f64], y: &[f64]) -> GpModel {
    GpModel::fit_with_hyperparams(x, 3, y, &fixed(), cfg).unwrap()
}

#[test]
fn iterative_weights_equal_cholesky_weights() {
    let (n, d) = (500, 3);
    let x = inputs(n, d, -2.0, 2.0, 61);
    let y = targets(&x, d, 0.05, 62);
    let exact = fit(&cholesky(), &x, &y);
    let mut cfg = iterative(40);
    cfg.fit.threads = 2;
    let it = fit(&cfg, &x, &y);
    assert_eq!(it.kind(), ModelKind::Iterative);
    assert_eq!(it.basis_len(), n);
    assert!(it.report().solver_rel_residual < 1e-9, "{:?}", it.report());
    assert!(it.report().solver_iterations > 0);
    let mut ws = PredictWorkspace::new();
    for q in inputs(50, d, -2.5, 2.5, 63).chunks_exact(d) {
        let a = exact.predict_mean(q, &mut ws).unwrap();
        let b = it.predict_mean(q, &mut ws).unwrap();
        assert!((a - b).abs() < 1e-6, "{a} vs {b}");
    }
}

#[test]
fn sparse_with_every_point_inducing_is_exact() {
    let (n, d) = (150, 3);
    let x = inputs(n, d, -2.0, 2.0, 64);
    let y = targets(&x, d, 0.05, 65);
    let exact = fit(&cholesky(), &x, &y);
    let sp = fit(&sparse(n), &x, &y);
    assert_eq!(sp.kind(), ModelKind::Sparse);
    let mut ws = PredictWorkspace::new();
    for q in inputs(40, d, -2.5, 2.5, 66).chunks_exact(d) {
        let a = exact.predict(q, &mut ws).unwrap();
        let b = sp.predict(q, &mut ws).unwrap();
        // Only the K_mm jitter separates them.
        assert!((a.mean - b.mean).abs() < 1e-4, "{a:?} vs {b:?}");
        assert!((a.variance - b.variance).abs() < 1e-4, "{a:?} vs {b:?}");
    }
}

#[test]
fn sparse_approaches_exact_as_inducing_points_grow() {
    let (n, d) = (400, 3);
    let x = inputs(n, d, -2.0, 2.0, 67);
    let y = targets(&x, d, 0.05, 68);
    let exact = fit(&cholesky(), &x, &y);
    let xt = inputs(100, d, -1.8, 1.8, 69);
    let mut ws = PredictWorkspace::new();
    let err = |m: &GpModel, ws: &mut PredictWorkspace| -> f64 {
        xt.chunks_exact(d)
            .map(|q| (m.predict_mean(q, ws).unwrap() - exact.predict_mean(q, ws).unwrap()).powi(2))
            .sum::<f64>()
            / 100.0
    };
    let e10 = err(&fit(&sparse(10), &x, &y), &mut ws);
    let e40 = err(&fit(&sparse(40), &x, &y), &mut ws);
    let e160 = err(&fit(&sparse(160), &x, &y), &mut ws);
    assert!(e40 < e10 && e160 < e40, "{e10} {e40} {e160}");
    assert!(e160 < 1e-4, "{e160}");
}

#[test]
fn hyperparameter_search_uses_a_seeded_subset() {
    let (n, d) = (600, 3);
    let x = inputs(n, d, -2.0, 2.0, 70);
    let y = targets(&x, d, 0.05, 71);
    let mut cfg = sparse(50);
    cfg.fit.subset_size = 150;
    let a = GpModel::fit(&x, d, &y, &cfg).unwrap();
    let stats = a.report().hyper_fit.as_ref().unwrap();
    assert_eq!(stats.n_fit, 150);
    assert_eq!(a.report().n_train, n);
    // Same seed: identical model, byte for byte.
    let b = GpModel::fit(&x, d, &y, &cfg).unwrap();
    assert!(a.to_bytes() == b.to_bytes(), "same seed, different model");
    // Another seed: another subset, other hyperparameters.
    cfg.seed = 1;
    let c = GpModel::fit(&x, d, &y, &cfg).unwrap();
    assert_ne!(a.hyperparams(), c.hyperparams());
}
