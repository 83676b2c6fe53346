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

/// The projection at the shipped hold speed, with the motion test at `chi2` (0: off).
fn projection(chi2: f64) -> Projection {
    let cfg = ProjectionConfig {
        speed_hold_mps: 0.05,
        heading_chi2: chi2,
        ..ProjectionConfig::default()
    };
    Projection::new(&cfg, 30.0).unwrap()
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
    let mut p = projection(chi2);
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

/// θ_t and ω_t at the first frame whose heading leaves the one held while stopped: a target
/// that moved along +x, stopped for 3 s, and sets off at 0.5 m/s² along `dir_rad`, its
/// velocity estimate exact. `fixes`: with the position estimate (the motion test runs).
fn first_new_heading(chi2: f64, fixes: bool, dir_rad: f64) -> (f64, f64, f64) {
    let mut p = projection(chi2);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut at = |p: &mut Projection, k: usize, v: [f64; 2], xy: [f64; 2]| {
        let f = fix(&mut rng, xy[0], xy[1]);
        p.update_at(k as f64 * DT_S, v[0], v[1], fixes.then_some(f))
            .unwrap()
    };
    for k in 0..60 {
        at(&mut p, k, [0.5, 0.0], [0.5 * k as f64 * DT_S, 0.0]);
    }
    let x0 = 0.5 * 60.0 * DT_S;
    for k in 60..150 {
        at(&mut p, k, [0.0, 0.0], [x0, 0.0]);
    }
    let (c, s) = (dir_rad.cos(), dir_rad.sin());
    for k in 150..300 {
        let tau = (k - 150) as f64 * DT_S;
        let (v, d) = (0.5 * tau, 0.25 * tau * tau);
        let out = at(&mut p, k, [v * c, v * s], [x0 + d * c, d * s]);
        if out.theta_rad.abs() > 1e-6 {
            return (tau, out.theta_rad, out.omega_radps);
        }
    }
    panic!("no new heading in 5 s");
}

#[test]
fn a_target_that_sets_off_takes_up_its_new_heading_at_once() {
    let dir = 2.0;
    let (tau, theta, omega) = first_new_heading(CHI2_99, true, dir);
    // The set-off restarts the low-pass at that fix's heading, as a long gap does.
    assert!(
        (theta - dir).abs() < 1e-9 && omega == 0.0,
        "θ_t {theta} rad, ω_t {omega} rad/s at the set-off ({tau:.2} s), not {dir} and 0"
    );
    // Without the test the low-pass turns from the held heading: at the same frame it is
    // still far from the new one (0.5 Hz: about 0.45 s of group delay).
    let (tau_off, theta_off, _) = first_new_heading(0.0, true, dir);
    assert!(tau_off <= tau, "without the test the heading came later");
    assert!(
        (theta_off - dir).abs() > 1.0,
        "without the test θ_t already at {theta_off} rad"
    );
    let (_, theta_nofix, _) = first_new_heading(CHI2_99, false, dir);
    assert_eq!(theta_nofix, theta_off, "without a fix the test is skipped");
}

#[test]
fn set_off_marks_only_the_fix_where_a_stopped_target_leaves() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut t = MotionTest::new(CHI2_99);
    let mut off = MotionTest::new(0.0);
    let mut marks = Vec::new();
    for k in 0..240 {
        let tau = (k as f64 - 120.0).max(0.0) * DT_S;
        let f = fix(&mut rng, 0.25 * tau * tau, 0.0);
        let h = t.heading_from(k as f64 * DT_S, f, true);
        off.heading_from(k as f64 * DT_S, f, true);
        assert!(!off.set_off(), "the test off marked a set-off");
        if t.set_off() {
            assert!(h, "the set-off fix gave no heading");
            marks.push(k);
        }
    }
    assert_eq!(marks.len(), 1, "set-offs at frames {marks:?}");
    assert!(
        marks[0] > 120,
        "set off at frame {} before it moved",
        marks[0]
    );
}
