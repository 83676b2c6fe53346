//! The bank fit (fit.rs) and its validation (validation.rs) on a synthetic dataset whose
//! outputs are a known smooth function of the features plus Gaussian noise of known variance.

use atoc_allocator::features::{FeatureSet, Features};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::common::{feature_sample, random_features, tiny_gp};

use approx::assert_relative_eq;
use atoc_allocator::fit::{fit_bank, training_matrix};
use atoc_allocator::generate::GeneratorConfig;
use atoc_allocator::validation::{ValidationReport, validate_bank};
use atoc_allocator::{AllocatorError, Dataset, DatasetMeta, Generator, Sample, Split};
use atoc_control::DdrParams;
use atoc_gp::{GpConfig, GpKey, GpOutput};
use atoc_nmpc::{NmpcConfig, NoClock};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Noise standard deviations of (ω_dr, ω_dl, T).
const NOISE: [f64; 3] = [0.05, 0.05, 2e-4];

/// The smooth truth behind the synthetic outputs.
fn truth(h: u16, x: &[f64; 6]) -> [f64; 3] {
    let k = f64::from(h) / 30.0;
    [
        k * (1.5 * (2.0 * x[0]).sin() + 0.2 * x[2]) + x[4],
        (3.0 * x[1]).cos() + 0.15 * x[3] + 0.5 * k * x[5],
        1e-3 * (1.0 + f64::from(h) / 10.0) * (1.0 + 0.5 * x[0] + 0.2 * x[1]),
    ]
}

/// `n` samples per horizon, every 5th group pair (40 %) held out for validation.
fn synthetic(horizons: &[u16], n: usize, seed: u64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = NOISE.map(|s| Normal::new(0.0, s).unwrap());
    let mut samples = Vec::new();
    for &h in horizons {
        for i in 0..n {
            let features = random_features(&mut rng);
            let f = truth(h, &features);
            let y = std::array::from_fn(|k| f[k] + noise[k].sample(&mut rng));
            let split = if i % 5 < 2 {
                Split::Validation
            } else {
                Split::Train
            };
            samples.push(feature_sample(i as u32, split, h, features, y));
        }
    }
    Dataset {
        meta: meta(horizons, seed),
        samples,
    }
}

fn meta(horizons: &[u16], seed: u64) -> DatasetMeta {
    let generator = GeneratorConfig {
        seed,
        horizons: horizons.to_vec(),
        ..GeneratorConfig::default()
    };
    DatasetMeta::new(generator, NmpcConfig::default(), DdrParams::thesis(), 1.0)
}

/// Random robot poses with the target within 3 cm; the robot turns toward the side the
/// target is on: ω_dr = −ω_dl = 5·tanh(y_b / 1 cm), as the NMPC's saturating first input
/// does near the target. The thesis features see only the distance, not the side.
fn directional(n: usize, seed: u64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.05).unwrap();
    let samples = (0..n)
        .map(|i| {
            let (x, y) = (rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
            let theta: f64 = rng.random_range(-3.1..3.1);
            let (xb, yb): (f64, f64) =
                (rng.random_range(-0.03..0.03), rng.random_range(-0.03..0.03));
            let (s, c) = theta.sin_cos();
            let mut state = [0.0; 9];
            state[..3].copy_from_slice(&[x, y, theta]);
            let target = [
                x + c * xb - s * yb,
                y + s * xb + c * yb,
                theta + rng.random_range(-0.2..0.2),
                0.2,
                0.0,
            ];
            let turn = 5.0 * (yb / 0.01).tanh() + noise.sample(&mut rng);
            Sample {
                group: i as u32,
                generator: Generator::Educated,
                split: if i % 5 == 0 {
                    Split::Validation
                } else {
                    Split::Train
                },
                horizon: 30,
                step: 0,
                state,
                target,
                features: Features::from_arrays(&state, &target).gp_input(),
                omega_dr_radps: turn,
                omega_dl_radps: -turn,
                solve_time_s: 1e-3 + 1e-5 * noise.sample(&mut rng),
                iterations: 5,
                converged: true,
            }
        })
        .collect();
    Dataset {
        meta: meta(&[30], seed),
        samples,
    }
}

/// Exact GP with a short hyperparameter search: small and fast.
fn tiny_cfg() -> GpConfig {
    tiny_gp(250, 100, 60)
}

/// A clock that advances by 1 s on every read.
fn ticking(counter: &AtomicU64) -> impl Fn() -> f64 + Sync + '_ {
    move || counter.fetch_add(1, Ordering::SeqCst) as f64
}

#[test]
fn training_matrix_is_the_rows_of_one_horizon_and_split() {
    let ds = synthetic(&[10, 30], 20, 1);
    let (x, y) = training_matrix(&ds, FeatureSet::Thesis, 30, Split::Train);
    let rows: Vec<&Sample> = ds
        .samples
        .iter()
        .filter(|s| s.horizon == 30 && s.split == Split::Train)
        .collect();
    assert_eq!(rows.len(), 12);
    assert_eq!(x.len(), 6 * rows.len());
    for (i, s) in rows.iter().enumerate() {
        assert_eq!(&x[6 * i..6 * i + 6], &s.features);
        assert_eq!(y[0][i], s.omega_dr_radps);
        assert_eq!(y[1][i], s.omega_dl_radps);
        assert_eq!(y[2][i], s.solve_time_s);
    }
    let (xv, yv) = training_matrix(&ds, FeatureSet::Thesis, 30, Split::Validation);
    assert_eq!((xv.len(), yv[2].len()), (6 * 8, 8));
    let (xe, ye) = training_matrix(&ds, FeatureSet::Thesis, 60, Split::Train);
    assert!(xe.is_empty() && ye.iter().all(Vec::is_empty));
}

#[test]
fn fit_validate_recovers_the_noise_variance() {
    let ds = synthetic(&[10, 30], 400, 7);
    let counter = AtomicU64::new(0);
    let clock = ticking(&counter);
    let out = fit_bank(&ds, FeatureSet::Thesis, &tiny_cfg(), 1, &clock).unwrap();

    // 3 GPs per horizon, in bank order, each on that horizon's 240 training samples.
    let keys: Vec<GpKey> = [10u32, 30]
        .iter()
        .flat_map(|&h| GpOutput::ALL.map(|output| GpKey { horizon: h, output }))
        .collect();
    assert_eq!(out.bank.keys(), keys.as_slice());
    assert_eq!(out.per_model.len(), 6);
    for ((k, s), m) in out.per_model.iter().zip(out.bank.models()) {
        assert_eq!(s.n_train, 240, "{k}");
        assert_eq!(s.hyperparams, m.hyperparams_original_units());
        assert_eq!(s.hyperparams.length_scales.len(), 6);
        assert!(s.report.hyper_fit.is_some());
        // Two clock reads per model (1 s apart on the ticking clock).
        assert_eq!(s.fit_wall_s, 1.0);
    }
    // Start, 2 reads per model (6 of them), end.
    assert_eq!(out.fit_wall_s, 13.0);

    let rep = validate_bank(&out.bank, &ds, FeatureSet::Thesis, Split::Validation).unwrap();
    assert_eq!(rep.split, Split::Validation);
    assert_eq!(
        rep.rows.iter().map(|r| r.horizon).collect::<Vec<_>>(),
        [10, 30]
    );
    let mut ws = out.bank.workspace();
    for row in &rep.rows {
        assert_eq!(row.n, 160);
        for (j, output) in GpOutput::ALL.into_iter().enumerate() {
            // The model explains the smooth part: what is left is the noise (the sample
            // MSE of 160 draws has a relative standard deviation of about 11 %).
            let ratio = row.mse[j] / (NOISE[j] * NOISE[j]);
            assert!(
                (0.6..1.6).contains(&ratio),
                "N={} {output:?}: MSE/σ² = {ratio}",
                row.horizon
            );
            assert_relative_eq!(row.rmse[j], row.mse[j].sqrt(), max_relative = 1e-15);
            assert!(row.max_abs[j] >= row.rmse[j]);

            // Independently: predict_mean of the model, the MSE of eq. 7.1.9 by hand.
            let key = GpKey {
                horizon: u32::from(row.horizon),
                output,
            };
            let model = out.bank.get(key).unwrap();
            let val: Vec<&Sample> = ds.select(row.horizon, Split::Validation).collect();
            let mut pairs = Vec::new();
            let mut mse = 0.0;
            for s in &val {
                let y = [s.omega_dr_radps, s.omega_dl_radps, s.solve_time_s][j];
                let p = model.predict_mean(&s.features, &mut ws).unwrap();
                mse += (y - p).powi(2) / val.len() as f64;
                pairs.push((y, p));
            }
            assert_relative_eq!(row.mse[j], mse, max_relative = 1e-12);
            assert_eq!(rep.points_of(key).unwrap(), pairs.as_slice());
        }
    }

    // The training error is the noise too, slightly below it (the fit saw these points).
    let train = validate_bank(&out.bank, &ds, FeatureSet::Thesis, Split::Train).unwrap();
    for (t, v) in train.rows.iter().zip(&rep.rows) {
        assert_eq!(t.n, 240);
        assert!(t.mse[0] < 1.6 * v.mse[0]);
    }

    let md = rep.markdown_tables();
    assert!(md.contains("Table 7.3") && md.contains("Table 7.4"), "{md}");
    assert!(
        md.contains("| 10 | 160 |") && md.contains("| 30 | 160 |"),
        "{md}"
    );
    assert!(md.contains("[s²]") && md.contains("[ms]"), "{md}");
    assert!(!md.contains("µs"));
    let md_t = ValidationReport {
        predict_means_us: Some(12.5),
        ..rep.clone()
    }
    .markdown_tables();
    assert!(md_t.contains("12.5 µs"), "{md_t}");

    // Rows serialize; the points do not.
    let json = serde_json::to_string(&rep).unwrap();
    let back: ValidationReport = serde_json::from_str(&json).unwrap();
    assert_eq!(back.rows, rep.rows);
    assert!(back.points.is_empty());
}

#[test]
fn the_bank_does_not_depend_on_workers() {
    let ds = synthetic(&[10, 30], 120, 3);
    let a = fit_bank(&ds, FeatureSet::Thesis, &tiny_cfg(), 1, &NoClock).unwrap();
    let b = fit_bank(&ds, FeatureSet::Thesis, &tiny_cfg(), 6, &NoClock).unwrap();
    assert_eq!(a.bank.to_bytes(), b.bank.to_bytes());
    assert_eq!(a.per_model, b.per_model);
    assert_eq!(a.fit_wall_s, 0.0);
    assert!(a.per_model.iter().all(|(_, s)| s.fit_wall_s == 0.0));
}

#[test]
fn fit_errors() {
    let mut ds = synthetic(&[10, 30], 30, 4);
    ds.samples
        .iter_mut()
        .filter(|s| s.horizon == 30)
        .for_each(|s| s.split = Split::Validation);
    assert!(matches!(
        fit_bank(&ds, FeatureSet::Thesis, &tiny_cfg(), 1, &NoClock),
        Err(AllocatorError::Empty(m)) if m.contains("N=30")
    ));
    ds.samples.clear();
    assert!(matches!(
        fit_bank(&ds, FeatureSet::Thesis, &tiny_cfg(), 1, &NoClock),
        Err(AllocatorError::Empty(_))
    ));
    // A non-finite feature is the GP crate's error, tagged with the horizon.
    let mut ds = synthetic(&[10], 30, 5);
    ds.samples[2].features[2] = f64::NAN; // a training sample
    assert!(matches!(
        fit_bank(&ds, FeatureSet::Thesis, &tiny_cfg(), 1, &NoClock),
        Err(AllocatorError::Fit { horizon: 10, .. })
    ));
}

#[test]
fn validation_errors() {
    let small = synthetic(&[10], 60, 6);
    let bank = fit_bank(&small, FeatureSet::Thesis, &tiny_cfg(), 1, &NoClock)
        .unwrap()
        .bank;
    // Validating a horizon the bank does not have.
    let other = synthetic(&[10, 30], 20, 6);
    assert!(matches!(
        validate_bank(&bank, &other, FeatureSet::Thesis, Split::Validation),
        Err(AllocatorError::Gp(atoc_gp::GpError::MissingKey(_)))
    ));
    // No samples of the split at all.
    let mut none = small.clone();
    none.samples.iter_mut().for_each(|s| s.split = Split::Train);
    assert!(matches!(
        validate_bank(&bank, &none, FeatureSet::Thesis, Split::Validation),
        Err(AllocatorError::Empty(_))
    ));
}

#[test]
fn body_frame_features_learn_the_side_the_thesis_features_cannot_see() {
    let ds = directional(500, 21);
    let mse = |set| {
        let bank = fit_bank(&ds, set, &tiny_cfg(), 2, &NoClock).unwrap().bank;
        validate_bank(&bank, &ds, set, Split::Validation)
            .unwrap()
            .rows[0]
            .mse[0]
    };
    let variance = {
        let v: Vec<f64> = ds
            .select(30, Split::Validation)
            .map(|s| s.omega_dr_radps)
            .collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64
    };
    let (thesis, body) = (mse(FeatureSet::Thesis), mse(FeatureSet::BodyFrame));
    assert!(
        thesis > 0.5 * variance,
        "thesis {thesis} vs variance {variance}"
    );
    assert!(
        body < 0.05 * variance,
        "body frame {body} vs variance {variance}"
    );
}

#[test]
fn a_bank_of_one_feature_set_is_refused_on_the_inputs_of_another() {
    let ds = directional(60, 3);
    let bank = fit_bank(&ds, FeatureSet::Thesis, &tiny_cfg(), 1, &NoClock)
        .unwrap()
        .bank;
    assert!(matches!(
        validate_bank(&bank, &ds, FeatureSet::BodyFrame, Split::Validation),
        Err(AllocatorError::Invalid { .. })
    ));
}
