//! Save/load round trips and the bank of GPs.
#![allow(clippy::needless_range_loop)]

use crate::common::*;
use atoc_gp::{BANK_VERSION, GpBank, GpError, GpKey, GpModel, GpOutput, PredictWorkspace};

#[test]
fn round_trip_gives_identical_predictions() {
    let (n, d) = (120, 3);
    let x = inputs(n, d, -2.0, 2.0, 91);
    let y = targets(&x, d, 0.1, 92);
    for cfg in [cholesky(), iterative(20), sparse(30)] {
        let model = GpModel::fit(&x, d, &y, &cfg).unwrap();
        let back = GpModel::from_bytes(&model.to_bytes()).unwrap();
        assert!(
            back.to_bytes() == model.to_bytes(),
            "{:?} bytes differ",
            model.kind()
        );
        let mut ws = PredictWorkspace::new();
        for q in inputs(20, d, -3.0, 3.0, 93).chunks_exact(d) {
            let a = model.predict(q, &mut ws).unwrap();
            let b = back.predict(q, &mut ws).unwrap();
            assert_eq!(a, b);
            assert_eq!(
                model.predict_mean(q, &mut ws).unwrap(),
                back.predict_mean(q, &mut ws).unwrap()
            );
        }
    }
}

fn bank_data() -> (Vec<f64>, Vec<(GpKey, Vec<f64>)>) {
    let (n, d) = (150, 3);
    let x = inputs(n, d, -2.0, 2.0, 94);
    let mut t = Vec::new();
    for (h, horizon) in [30u32, 10].into_iter().enumerate() {
        for (o, output) in GpOutput::ALL.into_iter().enumerate() {
            let y: Vec<f64> = x
                .chunks_exact(d)
                .map(|r| smooth(r) * (1.0 + h as f64) + o as f64 * r[1])
                .collect();
            t.push((GpKey { horizon, output }, y));
        }
    }
    (x, t)
}

#[test]
fn bank_fits_predicts_and_round_trips() {
    let (x, t) = bank_data();
    let targets: Vec<(GpKey, &[f64])> = t.iter().map(|(k, y)| (*k, y.as_slice())).collect();
    let cfg = sparse(40);
    let bank = GpBank::fit(&x, 3, &targets, &cfg, 2).unwrap();
    assert_eq!(bank.len(), 6);
    assert_eq!(bank.dim(), 3);
    // Sorted by (horizon, output).
    assert!(bank.keys().windows(2).all(|w| w[0] < w[1]));
    assert_eq!(
        bank.keys()[0],
        GpKey {
            horizon: 10,
            output: GpOutput::WheelSpeedRight
        }
    );
    // Worker count does not change the models.
    let serial = GpBank::fit(&x, 3, &targets, &cfg, 1).unwrap();
    assert!(
        serial.to_bytes() == bank.to_bytes(),
        "bank depends on workers"
    );
    // Batched means equal the individual models'.
    let mut ws = bank.workspace();
    let mut out = vec![0.0; bank.len()];
    let q = [0.3, -0.4, 1.1];
    bank.predict_means(&q, &mut ws, &mut out).unwrap();
    for (i, key) in bank.keys().iter().enumerate() {
        let m = bank.get(*key).unwrap();
        assert_eq!(
            out[i],
            m.predict_mean(&q, &mut PredictWorkspace::new()).unwrap()
        );
        assert_eq!(bank.index_of(*key), Some(i));
    }
    // Models differ per key (each fitted to its own target).
    assert!(out.windows(2).all(|w| w[0] != w[1]));
    let back = GpBank::from_bytes(&bank.to_bytes()).unwrap();
    let mut out2 = vec![0.0; back.len()];
    back.predict_means(&q, &mut ws, &mut out2).unwrap();
    assert_eq!(out, out2);
    assert_eq!(back.keys(), bank.keys());
    // Errors.
    assert!(
        bank.get(GpKey {
            horizon: 99,
            output: GpOutput::SolveTime
        })
        .is_none()
    );
    assert!(matches!(
        bank.predict_means(&q, &mut ws, &mut out[..3]),
        Err(GpError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        bank.predict_means(&q[..2], &mut ws, &mut out),
        Err(GpError::DimensionMismatch { .. })
    ));
    let mut v: serde_json::Value = serde_json::from_slice(&bank.to_bytes()).unwrap();
    v["version"] = serde_json::json!(BANK_VERSION + 7);
    assert!(matches!(
        GpBank::from_bytes(&serde_json::to_vec(&v).unwrap()),
        Err(GpError::UnsupportedVersion { .. })
    ));
    assert!(matches!(GpBank::from_bytes(b"[]"), Err(GpError::Decode(_))));
}

#[test]
fn bank_rejects_duplicates_and_mixed_dimensions() {
    let x = inputs(30, 2, -1.0, 1.0, 95);
    let y = targets(&x, 2, 0.1, 96);
    let a = GpModel::fit(&x, 2, &y, &cholesky()).unwrap();
    let x1: Vec<f64> = x.iter().step_by(2).copied().collect();
    let b = GpModel::fit(&x1, 1, &y, &cholesky()).unwrap();
    let k = GpKey {
        horizon: 10,
        output: GpOutput::SolveTime,
    };
    let k2 = GpKey {
        horizon: 30,
        output: GpOutput::SolveTime,
    };
    assert!(matches!(
        GpBank::new(vec![(k, a.clone()), (k, a.clone())]),
        Err(GpError::InvalidConfig(_))
    ));
    assert!(matches!(
        GpBank::new(vec![(k, a.clone()), (k2, b)]),
        Err(GpError::DimensionMismatch { .. })
    ));
    assert!(matches!(GpBank::new(vec![]), Err(GpError::Empty(_))));
    assert!(matches!(
        GpBank::fit(&x, 2, &[(k, &y[..10])], &cholesky(), 1),
        Err(GpError::DimensionMismatch { .. })
    ));
}
