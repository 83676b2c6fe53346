//! Bad input gives typed errors, never a panic.
#![allow(clippy::needless_range_loop)]

use crate::common::*;
use atoc_gp::{GpConfig, GpError, GpModel, Hyperparams, MODEL_VERSION, PredictWorkspace, Solver};

fn small() -> (Vec<f64>, Vec<f64>) {
    let x = inputs(20, 2, -1.0, 1.0, 81);
    let y = targets(&x, 2, 0.1, 82);
    (x, y)
}

#[test]
fn bad_training_data() {
    let (x, y) = small();
    let cfg = cholesky();
    let err = |x: &[f64], d: usize, y: &[f64]| GpModel::fit(x, d, y, &cfg).unwrap_err();
    assert!(matches!(err(&x, 0, &y), GpError::Empty(_)));
    assert!(matches!(err(&[], 2, &[]), GpError::Empty(_)));
    assert!(matches!(
        err(&x[..39], 2, &y),
        GpError::DimensionMismatch { .. }
    ));
    assert!(matches!(
        err(&x, 2, &y[..19]),
        GpError::DimensionMismatch { .. }
    ));
    let mut xn = x.clone();
    xn[7] = f64::NAN;
    assert_eq!(
        err(&xn, 2, &y),
        GpError::NonFinite {
            what: "x",
            index: 7
        }
    );
    let mut yn = y.clone();
    yn[3] = f64::INFINITY;
    assert_eq!(
        err(&x, 2, &yn),
        GpError::NonFinite {
            what: "y",
            index: 3
        }
    );
}

#[test]
fn bad_configuration_and_hyperparameters() {
    let (x, y) = small();
    let mut cfg = cholesky();
    cfg.fit.restarts = 0;
    assert!(matches!(
        GpModel::fit(&x, 2, &y, &cfg),
        Err(GpError::InvalidConfig(_))
    ));
    let mut cfg = cholesky();
    cfg.fit.noise_floor = -1.0;
    assert!(matches!(
        GpModel::fit(&x, 2, &y, &cfg),
        Err(GpError::InvalidConfig(_))
    ));
    let cfg = GpConfig {
        solver: Solver::Sparse {
            inducing: 0,
            selection: Default::default(),
        },
        ..GpConfig::default()
    };
    assert!(matches!(
        GpModel::fit(&x, 2, &y, &cfg),
        Err(GpError::InvalidConfig(_))
    ));
    let h = Hyperparams::isotropic(2, -1.0, 1.0, 0.1);
    assert!(matches!(
        GpModel::fit_with_hyperparams(&x, 2, &y, &h, &cholesky()),
        Err(GpError::InvalidHyperparams(_))
    ));
    let h = Hyperparams::isotropic(3, 1.0, 1.0, 0.1);
    assert!(matches!(
        GpModel::fit_with_hyperparams(&x, 2, &y, &h, &cholesky()),
        Err(GpError::DimensionMismatch { .. })
    ));
    let h = Hyperparams::isotropic(2, 1.0, f64::NAN, 0.1);
    assert!(matches!(
        atoc_gp::log_marginal_likelihood(&x, 2, &y, &h),
        Err(GpError::InvalidHyperparams(_))
    ));
}

#[test]
fn bad_queries() {
    let (x, y) = small();
    let model = GpModel::fit(&x, 2, &y, &cholesky()).unwrap();
    let mut ws = PredictWorkspace::new();
    assert!(matches!(
        model.predict_mean(&[0.0], &mut ws),
        Err(GpError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        model.predict_mean(&[0.0, f64::NAN], &mut ws),
        Err(GpError::NonFinite { .. })
    ));
    assert!(matches!(
        model.predict(&[0.0, 1.0, 2.0], &mut ws),
        Err(GpError::DimensionMismatch { .. })
    ));
}

#[test]
fn bad_bytes() {
    let (x, y) = small();
    let model = GpModel::fit(&x, 2, &y, &sparse(8)).unwrap();
    let bytes = model.to_bytes();
    assert!(matches!(
        GpModel::from_bytes(b"not json"),
        Err(GpError::Decode(_))
    ));
    assert!(matches!(
        GpModel::from_bytes(&bytes[..bytes.len() / 2]),
        Err(GpError::Decode(_))
    ));
    let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    v["version"] = serde_json::json!(MODEL_VERSION + 1);
    assert_eq!(
        GpModel::from_bytes(&serde_json::to_vec(&v).unwrap()).unwrap_err(),
        GpError::UnsupportedVersion {
            found: MODEL_VERSION + 1,
            supported: MODEL_VERSION
        }
    );
    // Consistent JSON, inconsistent model: one weight too many.
    let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    v["weights"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!(1.0));
    assert!(matches!(
        GpModel::from_bytes(&serde_json::to_vec(&v).unwrap()),
        Err(GpError::InvalidModel(_))
    ));
    // A negative length scale.
    let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    v["hyperparams"]["length_scales"][0] = serde_json::json!(-1.0);
    assert!(matches!(
        GpModel::from_bytes(&serde_json::to_vec(&v).unwrap()),
        Err(GpError::InvalidModel(_))
    ));
    // A broken Cholesky factor (non-positive diagonal).
    let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    v["variance"]["chol_a"][0] = serde_json::json!(0.0);
    assert!(matches!(
        GpModel::from_bytes(&serde_json::to_vec(&v).unwrap()),
        Err(GpError::InvalidModel(_))
    ));
    // Unknown fields are rejected.
    let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    v["extra"] = serde_json::json!(1);
    assert!(matches!(
        GpModel::from_bytes(&serde_json::to_vec(&v).unwrap()),
        Err(GpError::Decode(_))
    ));
}

#[test]
fn config_rejects_unknown_fields_and_has_defaults() {
    let c: GpConfig = serde_json::from_str("{}").unwrap();
    assert_eq!(c, GpConfig::default());
    assert_eq!(c.fit.subset_size, 2000);
    assert!(serde_json::from_str::<GpConfig>(r#"{"nope": 1}"#).is_err());
    assert!(serde_json::from_str::<GpConfig>(r#"{"fit": {"subset_sise": 5}}"#).is_err());
    let round: GpConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
    assert_eq!(round, c);
}

#[test]
fn absurd_dimensions_in_bytes_are_rejected() {
    let (x, y) = small();
    let model = GpModel::fit(&x, 2, &y, &cholesky()).unwrap();
    let mut v: serde_json::Value = serde_json::from_slice(&model.to_bytes()).unwrap();
    v["dim"] = serde_json::json!(u64::MAX);
    assert!(matches!(
        GpModel::from_bytes(&serde_json::to_vec(&v).unwrap()),
        Err(GpError::InvalidModel(_))
    ));
    assert!(matches!(
        GpModel::fit(&x, usize::MAX, &y, &cholesky()),
        Err(GpError::DimensionMismatch { .. })
    ));
}
