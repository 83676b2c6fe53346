//! The model file: round trip, strict decoding, the checks of `AllocatorModel::new`, and the
//! allocation-free predictor against the bank's own means.

use crate::common::{feature_sample, random_features, tiny_gp};

use atoc_allocator::calibration::InputCalibration;
use atoc_allocator::features::FeatureSet;
use atoc_test_support::allocated as allocations;

use atoc_allocator::features::FEATURE_NAMES;
use atoc_allocator::fit::fit_bank;
use atoc_allocator::generate::GeneratorConfig;
use atoc_allocator::model_file::{AllocatorModel, MODEL_FILE_VERSION, ModelMeta};
use atoc_allocator::select::Candidate;
use atoc_allocator::{AllocatorError, Dataset, DatasetMeta, Split};
use atoc_control::DdrParams;
use atoc_gp::{GpBank, GpConfig, GpKey, GpModel, GpOutput, Hyperparams, Solver};
use atoc_nmpc::{NmpcConfig, NoClock};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[global_allocator]
static ALLOCATOR: atoc_test_support::Counting = atoc_test_support::Counting;

/// Smooth synthetic outputs; solve times offset by `t_offset_s` (negative to test clamping).
fn synthetic(horizons: &[u16], n: usize, t_offset_s: f64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut samples = Vec::new();
    for &h in horizons {
        for i in 0..n {
            let x: [f64; 6] = random_features(&mut rng);
            let k = f64::from(h) / 30.0;
            let y = [
                k * (2.0 * x[0]).sin() + 0.2 * x[2] + rng.random_range(-0.05..0.05),
                (3.0 * x[1]).cos() + 0.1 * x[3] + rng.random_range(-0.05..0.05),
                t_offset_s + 1e-3 * k * (1.0 + x[0]) + rng.random_range(0.0..1e-4),
            ];
            let split = if i % 4 == 0 {
                Split::Validation
            } else {
                Split::Train
            };
            samples.push(feature_sample(i as u32, split, h, x, y));
        }
    }
    Dataset {
        meta: DatasetMeta::new(
            GeneratorConfig {
                seed: 99,
                horizons: horizons.to_vec(),
                ..GeneratorConfig::default()
            },
            NmpcConfig::default(),
            DdrParams::thesis(),
            2.5,
        ),
        samples,
    }
}

fn tiny_cfg() -> GpConfig {
    tiny_gp(100, 50, 30)
}

fn model_for(ds: &Dataset) -> AllocatorModel {
    let bank = fit_bank(ds, FeatureSet::Thesis, &tiny_cfg(), 3, &NoClock)
        .unwrap()
        .bank;
    AllocatorModel::new(ModelMeta::for_dataset(ds, FeatureSet::Thesis, "test"), bank).unwrap()
}

fn model() -> AllocatorModel {
    model_for(&synthetic(&[10, 30, 60, 100], 48, 0.0))
}

fn queries() -> Vec<[f64; 6]> {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    (0..20)
        .map(|_| {
            [
                rng.random_range(-0.5..1.5),
                rng.random_range(0.0..1.0),
                rng.random_range(-12.0..12.0),
                rng.random_range(-12.0..12.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-2.0..2.0),
            ]
        })
        .collect()
}

fn predict_all(m: &AllocatorModel) -> Vec<Vec<Candidate>> {
    let mut p = m.predictor();
    queries()
        .iter()
        .map(|q| {
            let mut out = Vec::new();
            p.predict(m, q, &mut out).unwrap();
            out
        })
        .collect()
}

/// Replaces the `"version":1` that starts the file.
fn with_version(bytes: &[u8], v: &str) -> Vec<u8> {
    let s = std::str::from_utf8(bytes).unwrap();
    let head = format!("{{\"version\":{MODEL_FILE_VERSION},");
    assert!(s.starts_with(&head));
    format!("{{\"version\":{v},{}", &s[head.len()..]).into_bytes()
}

#[test]
fn meta_for_dataset() {
    let ds = synthetic(&[30, 10], 8, 0.0);
    let m = ModelMeta::for_dataset(&ds, FeatureSet::Thesis, "n");
    assert_eq!(m.horizons, [10, 30]);
    assert_eq!(m.feature_names, FEATURE_NAMES);
    assert_eq!((m.n_train, m.n_validation), (12, 4));
    assert_eq!((m.cpu_factor, m.dataset_seed), (2.5, 99));
    assert_eq!(m.nmpc, ds.meta.nmpc);
}

#[test]
fn round_trip_predicts_identically() {
    let m = model();
    let bytes = m.to_bytes();
    let back = AllocatorModel::from_bytes(&bytes).unwrap();
    assert_eq!(back.meta, m.meta);
    assert_eq!(back.bank.to_bytes(), m.bank.to_bytes());
    assert_eq!(back.to_bytes(), bytes);
    let (a, b) = (predict_all(&m), predict_all(&back));
    assert_eq!(a, b);
    // The file is the documented JSON object, the bank nested as a value.
    let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(v["version"], MODEL_FILE_VERSION);
    assert_eq!(v["bank"]["version"], atoc_gp::BANK_VERSION);
    assert_eq!(v["meta"]["horizons"], serde_json::json!([10, 30, 60, 100]));
}

#[test]
fn predictions_are_the_bank_means_at_the_right_indices() {
    let m = model();
    let mut ws = m.bank.workspace();
    let mut means = vec![0.0; m.bank.len()];
    for (q, cands) in queries().iter().zip(predict_all(&m)) {
        m.bank.predict_means(q, &mut ws, &mut means).unwrap();
        assert_eq!(
            cands.iter().map(|c| c.horizon).collect::<Vec<_>>(),
            [10, 30, 60, 100]
        );
        for c in &cands {
            let at = |output| {
                let key = GpKey {
                    horizon: u32::from(c.horizon),
                    output,
                };
                means[m.bank.index_of(key).unwrap()]
            };
            assert_eq!(c.u_radps[0], at(GpOutput::WheelSpeedRight));
            assert_eq!(c.u_radps[1], at(GpOutput::WheelSpeedLeft));
            assert_eq!(c.time_s, at(GpOutput::SolveTime).max(0.0));
            // And directly from the model, independent of the bank's batching.
            let model = m
                .bank
                .get(GpKey {
                    horizon: u32::from(c.horizon),
                    output: GpOutput::WheelSpeedLeft,
                })
                .unwrap();
            assert_eq!(c.u_radps[1], model.predict_mean(q, &mut ws).unwrap());
        }
    }
}

#[test]
fn negative_time_means_are_clamped_to_zero() {
    let m = model_for(&synthetic(&[10, 30], 40, -0.01));
    let q = [0.5, 0.5, 0.0, 0.0, 0.0, 0.0];
    let mut ws = m.bank.workspace();
    let mut means = vec![0.0; m.bank.len()];
    m.bank.predict_means(&q, &mut ws, &mut means).unwrap();
    let key = GpKey {
        horizon: 10,
        output: GpOutput::SolveTime,
    };
    assert!(means[m.bank.index_of(key).unwrap()] < 0.0);
    let mut out = Vec::new();
    m.predictor().predict(&m, &q, &mut out).unwrap();
    assert!(out.iter().all(|c| c.time_s == 0.0), "{out:?}");
}

#[test]
fn predict_does_not_allocate_after_the_first_call() {
    let m = model();
    let mut p = m.predictor();
    let mut out = Vec::new();
    let qs = queries();
    let first = allocations();
    p.predict(&m, &qs[0], &mut out).unwrap();
    // The counter works: the first call grows `out`.
    assert!(allocations() > first);
    let before = allocations();
    for q in &qs {
        p.predict(&m, q, &mut out).unwrap();
    }
    assert_eq!(allocations() - before, 0);
    assert_eq!(out.len(), 4);
    // A caller that reserves up front never allocates at all.
    let mut reserved = Vec::with_capacity(4);
    let before = allocations();
    p.predict(&m, &qs[1], &mut reserved).unwrap();
    assert_eq!(allocations() - before, 0);
}

#[test]
fn predict_errors() {
    let m = model();
    let mut p = m.predictor();
    let mut out = Vec::new();
    let mut q = [0.0; 6];
    q[3] = f64::NAN;
    assert!(matches!(
        p.predict(&m, &q, &mut out),
        Err(AllocatorError::Gp(_))
    ));
    let other = model_for(&synthetic(&[10, 30], 24, 0.0));
    assert!(matches!(
        p.predict(&other, &[0.0; 6], &mut out),
        Err(AllocatorError::Invalid { .. })
    ));
}

#[test]
fn decoding_is_strict() {
    let m = model_for(&synthetic(&[10], 24, 0.0));
    let bytes = m.to_bytes();
    assert!(matches!(
        AllocatorModel::from_bytes(&with_version(&bytes, "2")),
        Err(AllocatorError::UnsupportedVersion {
            found: 2,
            supported: 1,
            ..
        })
    ));
    // The version is checked before the rest: a v2 file may look entirely different.
    assert!(matches!(
        AllocatorModel::from_bytes(br#"{"version":7,"whatever":[]}"#),
        Err(AllocatorError::UnsupportedVersion { found: 7, .. })
    ));
    let s = String::from_utf8(bytes.clone()).unwrap();
    let bad: Vec<Vec<u8>> = vec![
        [bytes.as_slice(), b" x"].concat(),
        [bytes.as_slice(), b"{}"].concat(),
        with_version(&bytes, "\"1\""),
        bytes[..bytes.len() - 1].to_vec(),
        b"".to_vec(),
        s.replacen("\"meta\":{", "\"meta\":{\"extra\":1,", 1)
            .into_bytes(),
        s.replacen("\"meta\":{", "\"extra\":1,\"meta\":{", 1)
            .into_bytes(),
        s.replacen(",\"notes\":\"test\"", "", 1).into_bytes(),
    ];
    for b in bad {
        let r = AllocatorModel::from_bytes(&b);
        assert!(
            matches!(r, Err(AllocatorError::Decode(_))),
            "{:?} for {}",
            r.err(),
            String::from_utf8_lossy(&b[b.len().saturating_sub(40)..])
        );
    }
    // Trailing whitespace is still JSON.
    assert!(AllocatorModel::from_bytes(&[bytes.as_slice(), b"\n"].concat()).is_ok());
    // The nested bank's own version is the GP crate's error.
    let b = s.replacen("\"bank\":{\"version\":1", "\"bank\":{\"version\":9", 1);
    assert!(matches!(
        AllocatorModel::from_bytes(b.as_bytes()),
        Err(AllocatorError::Gp(atoc_gp::GpError::UnsupportedVersion {
            found: 9,
            ..
        }))
    ));
    // A file whose meta claims a horizon the bank lacks decodes, then fails the checks.
    let b = s.replacen("\"horizons\":[10]", "\"horizons\":[10,30]", 1);
    assert!(matches!(
        AllocatorModel::from_bytes(b.as_bytes()),
        Err(AllocatorError::Invalid { field: "bank", .. })
    ));
}

/// A bank of `dim`-input GPs for the given keys (fixed hyperparameters: no search).
fn bank_of(keys: &[GpKey], dim: usize) -> GpBank {
    let x: Vec<f64> = (0..10 * dim).map(|i| (i as f64 * 0.37).sin()).collect();
    let y: Vec<f64> = (0..10).map(|i| i as f64 * 0.1).collect();
    let hyper = Hyperparams::isotropic(dim, 1.0, 1.0, 0.1);
    let cfg = GpConfig {
        solver: Solver::Cholesky,
        ..GpConfig::default()
    };
    let model = GpModel::fit_with_hyperparams(&x, dim, &y, &hyper, &cfg).unwrap();
    GpBank::new(keys.iter().map(|k| (*k, model.clone())).collect()).unwrap()
}

fn keys(horizons: &[u32]) -> Vec<GpKey> {
    horizons
        .iter()
        .flat_map(|&horizon| GpOutput::ALL.map(|output| GpKey { horizon, output }))
        .collect()
}

#[test]
fn new_checks_the_bank_against_the_meta() {
    let meta = ModelMeta::for_dataset(&synthetic(&[10, 30], 4, 0.0), FeatureSet::Thesis, "");
    assert!(AllocatorModel::new(meta.clone(), bank_of(&keys(&[10, 30]), 6)).is_ok());

    let invalid = |meta: ModelMeta, bank: GpBank| {
        let r = AllocatorModel::new(meta, bank);
        assert!(
            matches!(
                r,
                Err(AllocatorError::Invalid { .. } | AllocatorError::Empty(_))
            ),
            "{:?}",
            r.err()
        );
    };
    // Wrong input dimension.
    invalid(meta.clone(), bank_of(&keys(&[10, 30]), 5));
    // A missing output.
    let mut k = keys(&[10, 30]);
    k.retain(|k| !(k.horizon == 30 && k.output == GpOutput::SolveTime));
    invalid(meta.clone(), bank_of(&k, 6));
    // A horizon the meta does not list.
    invalid(meta.clone(), bank_of(&keys(&[10, 30, 60]), 6));
    // Meta problems.
    let bank = || bank_of(&keys(&[10, 30]), 6);
    invalid(
        ModelMeta {
            horizons: vec![30, 10],
            ..meta.clone()
        },
        bank(),
    );
    invalid(
        ModelMeta {
            horizons: vec![],
            ..meta.clone()
        },
        bank(),
    );
    let mut names = meta.clone();
    names.feature_names.swap(0, 1);
    invalid(names, bank());
    invalid(
        ModelMeta {
            cpu_factor: 0.0,
            ..meta.clone()
        },
        bank(),
    );
    // A calibration for another number of horizons, or with a negative scale.
    let floored = |scale: f64, offsets: Vec<f64>, floors: Vec<f64>| ModelMeta {
        calibration: Some(InputCalibration {
            input_scale: scale,
            input_offset: offsets,
            fitted_on: String::new(),
            time_floor_s: floors,
        }),
        ..meta.clone()
    };
    let calibrated = |scale: f64, offsets: Vec<f64>| floored(scale, offsets, Vec::new());
    invalid(calibrated(1.0, vec![0.0, 0.0, 0.0]), bank());
    invalid(calibrated(-0.1, vec![0.0, 0.0]), bank());
    invalid(calibrated(0.5, vec![f64::NAN, 0.0]), bank());
    // Time floors: one per horizon, finite and ≥ 0.
    invalid(floored(0.5, vec![0.0, 0.0], vec![0.001]), bank());
    invalid(floored(0.5, vec![0.0, 0.0], vec![0.001, -0.002]), bank());
    for floors in [Vec::new(), vec![0.001, 0.02]] {
        let ok = AllocatorModel::new(floored(0.5, vec![-20.0, 0.0], floors), bank()).unwrap();
        let back = AllocatorModel::from_bytes(&ok.to_bytes()).unwrap();
        assert_eq!(back.meta.calibration, ok.meta.calibration);
    }
}

#[test]
fn the_feature_set_is_part_of_the_model() {
    let ds = synthetic(&[10, 30], 4, 0.0);
    let body = ModelMeta::for_dataset(&ds, FeatureSet::BodyFrame, "");
    assert_eq!(body.feature_names, FeatureSet::BodyFrame.names());
    let m = AllocatorModel::new(body.clone(), bank_of(&keys(&[10, 30]), 8)).unwrap();
    let back = AllocatorModel::from_bytes(&m.to_bytes()).unwrap();
    assert_eq!(back.meta.feature_set, FeatureSet::BodyFrame);
    // 8 body-frame inputs against a 6-input bank, or thesis names on a body-frame set.
    assert!(AllocatorModel::new(body.clone(), bank_of(&keys(&[10, 30]), 6)).is_err());
    let mut names = body;
    names.feature_names = FeatureSet::Thesis
        .names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert!(AllocatorModel::new(names, bank_of(&keys(&[10, 30]), 8)).is_err());
    // A file written before feature sets existed has no `feature_set`: it is `thesis`.
    let thesis = model_for(&synthetic(&[10], 24, 0.0));
    let s = String::from_utf8(thesis.to_bytes()).unwrap();
    let old = s.replacen("\"feature_set\":\"thesis\",", "", 1);
    assert_ne!(old, s);
    let back = AllocatorModel::from_bytes(old.as_bytes()).unwrap();
    assert_eq!(back.meta.feature_set, FeatureSet::Thesis);
}

#[test]
fn input_targets_map_the_bank_means_to_candidates() {
    use atoc_allocator::model_file::InputTargets;
    let absolute = model();
    let with = |t| {
        let mut meta = absolute.meta.clone();
        meta.input_targets = t;
        AllocatorModel::new(meta, absolute.bank.clone()).unwrap()
    };
    let (diff, sq) = (
        with(InputTargets::Difference),
        with(InputTargets::SquaredDifference),
    );
    let base = predict_all(&absolute);
    let mut saw_negative = false;
    for ((b, d), s) in base.iter().zip(predict_all(&diff)).zip(predict_all(&sq)) {
        let last = b.last().unwrap();
        for ((bi, di), si) in b.iter().zip(&d).zip(&s) {
            assert_eq!((di.time_s, si.time_s), (bi.time_s, bi.time_s));
            if bi.horizon == last.horizon {
                assert_eq!((di.u_radps, si.u_radps), (bi.u_radps, bi.u_radps));
                assert_eq!(si.input_sq_radps2, Some([0.0, 0.0]));
                continue;
            }
            // Difference: the N_max mean plus the horizon's own.
            for w in 0..2 {
                assert_eq!(di.u_radps[w], bi.u_radps[w] + last.u_radps[w]);
            }
            assert_eq!(di.input_sq_radps2, None);
            // Squared: the mean (clamped at 0) is the expected term; u is N_max's.
            assert_eq!(si.u_radps, last.u_radps);
            let e = si.input_sq_radps2.unwrap();
            for (ew, bw) in e.iter().zip(bi.u_radps) {
                assert_eq!(*ew, bw.max(0.0));
                saw_negative |= bw < 0.0;
            }
        }
    }
    assert!(saw_negative, "the clamp was exercised");
    // The choice prices the expected term: C_u · E[(u − ũ)²] + c_T (T/τ)².
    let w = atoc_allocator::select::SelectionWeights::default();
    let s = &predict_all(&sq)[0];
    let sel = atoc_allocator::select::select(s, &w, true).unwrap();
    for (c, cost) in s.iter().zip(&sel.costs) {
        let e = c.input_sq_radps2.unwrap();
        let t = c.time_s / w.time_scale_s;
        let ext = if w.is_external(c.time_s) {
            w.c_ext
        } else {
            0.0
        };
        let want = w.c_u[0] * e[0] + w.c_u[1] * e[1] + w.c_t * t * t + ext;
        assert!(
            (cost - want).abs() <= 1e-12 * want.abs().max(1.0),
            "{cost} vs {want}"
        );
    }
}
