//! The input-term calibration: its regret replays the choice, and the fit finds what the
//! data supports.

use atoc_allocator::calibration::{CalibrationSet, InputCalibration, fit};
use atoc_allocator::select::{Candidate, SelectionWeights, price, select};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Periods of three horizons whose actual input terms are `a`, time terms `[1, 5, 30]`, and
/// predicted input terms `a + noise · N(0,1)`-ish (uniform), all eligible.
fn periods(n: usize, noise: f64, seed: u64) -> CalibrationSet {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut set = CalibrationSet::new(3);
    let rest = [1.0, 5.0, 30.0];
    for _ in 0..n {
        // Short horizons are usually close to the longest, sometimes far off.
        let far = rng.random_bool(0.3);
        let a0 = if far {
            rng.random_range(20.0..80.0)
        } else {
            rng.random_range(0.0..4.0)
        };
        let a1 = if far {
            rng.random_range(0.0..20.0)
        } else {
            rng.random_range(0.0..2.0)
        };
        let actual_input = [a0, a1, 0.0];
        let pred: Vec<f64> = actual_input
            .iter()
            .enumerate()
            .map(|(i, a)| {
                if i == 2 {
                    0.0
                } else {
                    (a + noise * rng.random_range(-1.0..1.0_f64)).max(0.0)
                }
            })
            .collect();
        let actual: Vec<f64> = actual_input.iter().zip(rest).map(|(a, r)| a + r).collect();
        set.push(&pred, &rest, &[true; 3], &actual, &[0.001, 0.005, 0.03])
            .unwrap();
    }
    set
}

#[test]
fn exact_predictions_have_no_regret_and_keep_the_identity() {
    let set = periods(400, 0.0, 1);
    assert_eq!(set.len(), 400);
    assert_eq!(set.regret(1.0, &[0.0; 3]), 0.0);
    let (c, g) = fit(&set).unwrap();
    assert_eq!(g, 0.0);
    assert_eq!((c.input_scale, c.input_offset.clone()), (1.0, vec![0.0; 3]));
    // Anything that ignores the predictions does worse here.
    assert!(set.regret(0.0, &[0.0; 3]) > 0.05);
}

#[test]
fn noisy_predictions_are_calibrated_and_the_fit_never_loses_to_the_identity() {
    for seed in 0..3 {
        let set = periods(600, 60.0, 10 + seed);
        let raw = set.regret(1.0, &[0.0; 3]);
        let (c, g) = fit(&set).unwrap();
        assert!(g <= raw, "fit {g} above the identity {raw}");
        // Noise of 60 against terms of 0–80: the identity is clearly beaten.
        assert!(g < 0.8 * raw, "seed {seed}: fit {g} vs identity {raw}");
        assert_eq!(c.input_offset[2], 0.0, "N_max's offset stays 0");
        assert_eq!(c.input_offset.len(), 3);
        // Its regret is the replay of that calibration.
        assert_eq!(g, set.regret(c.input_scale, &c.input_offset));
        // A constant choice is one of the calibrations the fit can reach (s = 0): it is at
        // least as good as the best constant on the grid's offsets.
        let constant = |i: usize| {
            let mut b = [160.0; 3];
            b[i] = -160.0;
            set.regret(0.0, &b)
        };
        let best_constant = (0..3).map(constant).fold(f64::INFINITY, f64::min);
        assert!(
            g <= best_constant + 1e-12,
            "{g} vs constant {best_constant}"
        );
    }
}

#[test]
fn the_replay_chooses_as_select_does() {
    // Candidates priced by `select` (with their calibration) and by the replay agree.
    let w = SelectionWeights {
        c_ext: 5.0,
        time_scale_s: 0.03,
        ..SelectionWeights::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..200 {
        let (s, b0, b1) = (
            rng.random_range(0.0..1.5),
            rng.random_range(-50.0..50.0),
            rng.random_range(-50.0..50.0),
        );
        let remote = rng.random_bool(0.7);
        let cands: Vec<Candidate> = [(10u16, 0.002), (30, 0.008), (100, 0.03)]
            .iter()
            .zip([b0, b1, 0.0])
            .map(|(&(h, t), b)| Candidate {
                remote_time_s: Some(rng.random_range(0.0..0.03)),
                input_scale: s,
                input_offset: b,
                ..Candidate::onboard(
                    h,
                    [rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0)],
                    t * rng.random_range(0.5..1.5),
                )
            })
            .collect();
        let sel = select(&cands, &w, remote).unwrap();
        let u_ref = cands[2].u_radps;
        let input: Vec<f64> = cands.iter().map(|c| c.input_term(u_ref, &w)).collect();
        let pricing: Vec<_> = cands.iter().map(|c| price(c, &w, remote)).collect();
        let rest: Vec<f64> = pricing.iter().map(|p| p.rest).collect();
        let eligible: Vec<bool> = pricing.iter().map(|p| p.eligible(remote)).collect();
        // Actual costs: 1 for select's choice, 2 for the others.
        let actual: Vec<f64> = (0..3)
            .map(|i| if i == sel.index { 1.0 } else { 2.0 })
            .collect();
        let mut set = CalibrationSet::new(3);
        set.push(&input, &rest, &eligible, &actual, &[0.0; 3])
            .unwrap();
        assert_eq!(set.regret(s, &[b0, b1, 0.0]), 0.0, "{cands:?}");
    }
}

#[test]
fn bad_periods_are_refused() {
    let mut set = CalibrationSet::new(3);
    assert!(
        set.push(&[0.0; 2], &[0.0; 3], &[true; 3], &[1.0; 3], &[0.0; 3])
            .is_err()
    );
    assert!(
        set.push(
            &[f64::NAN, 0.0, 0.0],
            &[0.0; 3],
            &[true; 3],
            &[1.0; 3],
            &[0.0; 3]
        )
        .is_err()
    );
    // A negative or non-finite solve time, or one too few.
    for t in [[-1e-3, 0.0, 0.0], [0.0, f64::NAN, 0.0]] {
        assert!(
            set.push(&[0.0; 3], &[0.0; 3], &[true; 3], &[1.0; 3], &t)
                .is_err()
        );
    }
    assert!(
        set.push(&[0.0; 3], &[0.0; 3], &[true; 3], &[1.0; 3], &[0.0; 2])
            .is_err()
    );
    assert!(set.is_empty());
    assert!(fit(&set).is_err());
    let mut other = CalibrationSet::new(2);
    other
        .push(&[0.0; 2], &[0.0; 2], &[true; 2], &[1.0; 2], &[0.0; 2])
        .unwrap();
    assert!(set.extend(&other).is_err());
}

/// The floors are each horizon's nearest-rank quantile of the recorded times, whatever the
/// order of the periods; a calibrated time is raised to its floor and never lowered.
#[test]
fn time_floors_are_quantiles_of_the_recorded_times() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    // Horizon i takes (i + 1) · t ms, t a shuffled 1..=101.
    let mut t: Vec<u32> = (1..=101).collect();
    for i in (1..t.len()).rev() {
        t.swap(i, rng.random_range(0..=i));
    }
    let mut set = CalibrationSet::new(3);
    assert!(set.time_floors(0.01).is_empty());
    for &ti in &t {
        let ms = f64::from(ti) * 1e-3;
        set.push(
            &[0.0; 3],
            &[0.0; 3],
            &[true; 3],
            &[1.0; 3],
            &[ms, 2.0 * ms, 3.0 * ms],
        )
        .unwrap();
    }
    // Rank round(q · 100): the (q·100 + 1)-th smallest of 1..=101.
    for (q, k) in [(0.0, 1.0), (0.01, 2.0), (0.5, 51.0), (1.0, 101.0)] {
        let f = set.time_floors(q);
        assert_eq!(f.len(), 3);
        for (i, fi) in f.iter().enumerate() {
            let want = (i + 1) as f64 * k * 1e-3;
            assert!(
                (fi - want).abs() <= 1e-15,
                "q {q}, horizon {i}: {fi} vs {want}"
            );
        }
    }
    let cal = InputCalibration {
        time_floor_s: set.time_floors(0.01),
        ..InputCalibration::identity(3)
    };
    cal.validate(3).unwrap();
    assert_eq!(cal.floor_time(1, 0.0), 0.004);
    assert_eq!(cal.floor_time(1, 0.01), 0.01);
    assert_eq!(InputCalibration::identity(3).floor_time(1, 0.0), 0.0);
    for bad in [
        vec![0.001; 2],
        vec![-0.001, 0.0, 0.0],
        vec![f64::NAN, 0.0, 0.0],
    ] {
        let c = InputCalibration {
            time_floor_s: bad,
            ..InputCalibration::identity(3)
        };
        assert!(c.validate(3).is_err());
    }
}
