//! Prediction does not allocate once its workspace is sized (counting allocator).
#![allow(clippy::needless_range_loop)]

use crate::common::*;
use atoc_gp::{GpBank, GpKey, GpModel, GpOutput, PredictWorkspace};
use atoc_test_support::allocations;

#[global_allocator]
static ALLOC: atoc_test_support::Counting = atoc_test_support::Counting;

#[test]
fn predictions_do_not_allocate() {
    let (n, d) = (200, 3);
    let x = inputs(n, d, -2.0, 2.0, 101);
    let y = targets(&x, d, 0.1, 102);
    let q = [0.1, 0.2, -0.3];
    for cfg in [cholesky(), iterative(20), sparse(25)] {
        let model = GpModel::fit(&x, d, &y, &cfg).unwrap();
        let mut ws = PredictWorkspace::for_model(&model);
        let (m, a) = allocations(|| model.predict_mean(&q, &mut ws).unwrap());
        assert_eq!(a, 0, "{:?} mean allocated", model.kind());
        let (p, a) = allocations(|| model.predict(&q, &mut ws).unwrap());
        assert_eq!(a, 0, "{:?} predict allocated", model.kind());
        assert!((p.mean - m).abs() < 1e-12);
        // A fresh workspace grows once, then stays.
        let mut fresh = PredictWorkspace::new();
        model.predict(&q, &mut fresh).unwrap();
        let (_, a) = allocations(|| model.predict(&q, &mut fresh).unwrap());
        assert_eq!(a, 0);
    }
    let k = |h, o| GpKey {
        horizon: h,
        output: o,
    };
    let models = vec![
        (
            k(10, GpOutput::SolveTime),
            GpModel::fit(&x, d, &y, &sparse(25)).unwrap(),
        ),
        (
            k(30, GpOutput::SolveTime),
            GpModel::fit(&x, d, &y, &iterative(20)).unwrap(),
        ),
    ];
    let bank = GpBank::new(models).unwrap();
    let mut ws = bank.workspace();
    let mut out = [0.0; 2];
    let (_, a) = allocations(|| bank.predict_means(&q, &mut ws, &mut out).unwrap());
    assert_eq!(a, 0);
}
