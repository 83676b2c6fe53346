//! The motion test behind a new heading of motion (`projection.heading_chi2`): hovering noise
//! gives no heading, a target that sets off gives one at once, and one that stops loses it.

use atoc_compute_node::camera::{
    MotionTest, PlanarFix, Projection, ProjectionConfig, STOP_AFTER_S,
};
use nalgebra::{Matrix2, Vector2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const DT_S: f64 = 1.0 / 30.0;
const SIGMA_M: f64 = 0.003;
const CHI2_99: f64 = 9.21;

fn fix(rng: &mut ChaCha8Rng, x: f64, y: f64) -> PlanarFix {
    let n = |rng: &mut ChaCha8Rng| -> f64 { rng.sample::<f64, _>(StandardNormal) * SIGMA_M };
    PlanarFix {
        p_m: Vector2::new(x + n(rng), y + n(rng)),
        cov_m2: Matrix2::identity() * (SIGMA_M * SIGMA_M),
    }
}

/// Frames of a hovering target (every one above the hold speed) that give a heading.
fn hover_headings(test: &mut MotionTest, rng: &mut ChaCha8Rng, t0_s: f64, frames: usize) -> usize {
    (0..frames)
        .filter(|&k| {
            let f = fix(rng, 1.0, -2.0);
            test.heading_from(t0_s + k as f64 * DT_S, f, true)
        })
        .count()
}

#[test]
fn off_the_test_is_the_hold_speed_alone() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut t = MotionTest::new(0.0);
    for k in 0..100 {
        let fast = k % 3 == 0;
        assert_eq!(
            t.heading_from(k as f64 * DT_S, fix(&mut rng, 0.0, 0.0), fast),
            fast
        );
    }
}

#[test]
fn a_hovering_target_above_the_hold_speed_gives_almost_no_heading() {
    for seed in 0..5 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut t = MotionTest::new(CHI2_99);
        let n = hover_headings(&mut t, &mut rng, 0.0, 3000);
        // Off, all 3000 would; at the 99 % quantile of a statistic with half the variance the
        // test assumes, a false start is rare and ends after STOP_AFTER_S.
        assert!(
            n <= 30,
            "seed {seed}: {n} of 3000 hovering frames gave a heading"
        );
    }
}

#[test]
fn a_target_that_sets_off_gives_a_heading_at_once_and_loses_it_when_it_stops() {
    let accel_mps2 = 0.5;
    for seed in 0..5 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut t = MotionTest::new(CHI2_99);
        let n = hover_headings(&mut t, &mut rng, 0.0, 60);
        assert!(n <= 1, "seed {seed}: {n} headings at rest");
        // Sets off along (0.6, 0.8) from rest at 2 s; the speed is above the hold throughout.
        let t0 = 60.0 * DT_S;
        let mut first = None;
        let mut pos = 0.0;
        for k in 0..90 {
            let tau = k as f64 * DT_S;
            pos = 0.5 * accel_mps2 * tau * tau;
            let f = fix(&mut rng, 1.0 + 0.6 * pos, -2.0 + 0.8 * pos);
            let h = t.heading_from(t0 + tau, f, true);
            match first {
                None if h => first = Some(tau),
                Some(_) => assert!(h, "seed {seed}: heading lost while moving at {tau:.2} s"),
                None => {}
            }
        }
        // 2·χ²·σ² of displacement (1.3 cm) is reached at 0.23 s; noise may take it a frame or
        // two either way.
        let started = first.expect("the moving target never gave a heading");
        assert!(started <= 0.35, "seed {seed}: heading after {started:.2} s");
        // Stops where it got to and hovers: no heading once STOP_AFTER_S has passed.
        let t1 = t0 + 90.0 * DT_S;
        let (x, y) = (1.0 + 0.6 * pos, -2.0 + 0.8 * pos);
        let settle = (STOP_AFTER_S / DT_S).ceil() as usize + 2;
        for k in 0..settle {
            t.heading_from(t1 + k as f64 * DT_S, fix(&mut rng, x, y), true);
        }
        let late = (0..300)
            .filter(|&k| {
                let tk = t1 + (settle + k) as f64 * DT_S;
                t.heading_from(tk, fix(&mut rng, x, y), true)
            })
            .count();
        assert!(
            late <= 3,
            "seed {seed}: {late} of 300 headings after stopping"
        );
    }
}

/// A target that moved along +x and then hovers, its velocity estimate noise above the hold
/// speed in random directions: θ_t's largest excursion, from 3 s into the hover on, from its
/// value then (the test keeps a heading of noise for STOP_AFTER_S after the stop, which the
/// low-pass has settled from by then).
fn hover_excursion(chi2: f64) -> f64 {
    let cfg = ProjectionConfig {
        speed_hold_mps: 0.05,
        heading_chi2: chi2,
        ..ProjectionConfig::default()
    };
    let mut p = Projection::new(&cfg, 30.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut x = 0.0;
    for k in 0..60 {
        x = 0.5 * k as f64 * DT_S;
        p.update_at(k as f64 * DT_S, 0.5, 0.0, Some(fix(&mut rng, x, 0.0)))
            .unwrap();
    }
    let mut worst: f64 = 0.0;
    let mut at_3s = None;
    for k in 60..600 {
        let a = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let out = p
            .update_at(
                k as f64 * DT_S,
                0.08 * a.cos(),
                0.08 * a.sin(),
                Some(fix(&mut rng, x, 0.0)),
            )
            .unwrap();
        if k >= 60 + 90 {
            let ref_rad = *at_3s.get_or_insert(out.theta_rad);
            worst = worst.max((out.theta_rad - ref_rad).abs());
        }
    }
    worst
}

#[test]
fn with_the_test_a_hovering_target_keeps_its_last_heading_of_motion() {
    let with = hover_excursion(CHI2_99);
    let without = hover_excursion(0.0);
    assert!(with < 0.01, "θ_t wandered {with} rad with the test");
    assert!(without > 0.3, "θ_t wandered only {without} rad without it");
}

#[test]
fn a_negative_quantile_is_refused() {
    let cfg = ProjectionConfig {
        heading_chi2: -1.0,
        ..ProjectionConfig::default()
    };
    assert!(Projection::new(&cfg, 30.0).is_err());
    let parsed: ProjectionConfig = toml::from_str("heading_chi2 = 9.21").unwrap();
    assert_eq!(parsed.heading_chi2, 9.21);
}
