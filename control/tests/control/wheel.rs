//! One wheel under its PI loop (A.1.4–A.1.9), Table 3.2 parameters.

use atoc_control::{DdrParams, WheelParams, rk4, wheel};
use nalgebra::{Complex, Vector3};
use proptest::prelude::*;

fn wheels() -> [(&'static str, WheelParams); 2] {
    [
        ("right", WheelParams::thesis_right()),
        ("left", WheelParams::thesis_left()),
    ]
}

fn max_re(p: &WheelParams) -> f64 {
    wheel::eigenvalues(p)
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn table_3_2_in_si_units() {
    // Table 3.2: L in mH, b in µN·m/(rad/s), J in g·m².
    let r = WheelParams::thesis_right();
    let l = WheelParams::thesis_left();
    assert_eq!((r.resistance_ohm, l.resistance_ohm), (2.0, 1.8));
    assert!(
        (r.inductance_h - 30.0 * 1e-3).abs() < 1e-18
            && (l.inductance_h - 20.0 * 1e-3).abs() < 1e-18
    );
    assert_eq!((r.motor_constant, l.motor_constant), (0.5, 0.6));
    assert!((r.friction - 0.1 * 1e-6).abs() < 1e-20 && (l.friction - 0.2 * 1e-6).abs() < 1e-20);
    assert!(
        (r.inertia_kg_m2 - 10.0 * 1e-3).abs() < 1e-18
            && (l.inertia_kg_m2 - 8.0 * 1e-3).abs() < 1e-18
    );
    assert_eq!((r.kp, r.ki, l.kp, l.ki), (0.1, 2.0, 0.2, 1.0));
    let d = DdrParams::thesis();
    assert_eq!((d.wheel_radius_m, d.axle_length_m), (0.034, 0.165));
    assert!(d.is_valid());
}

#[test]
fn matrices_follow_from_motor_and_pi_law() {
    // F x + G ω_d must equal 3.1.9 written out: L di/dt = v − R i − KΦ ω, J dω/dt = KΦ i − b ω,
    // ė = ω_d − ω, v = K_p (ω_d − ω) + K_i e.
    for (_, p) in wheels() {
        for &(x, wd) in &[
            (Vector3::new(0.3, 4.0, -1.2), 7.0),
            (Vector3::new(-2.0, -8.0, 3.0), -1.5),
        ] {
            let v = wheel::pi_voltage(&p, &x, wd);
            let expected = Vector3::new(
                (v - p.resistance_ohm * x[0] - p.motor_constant * x[1]) / p.inductance_h,
                (p.motor_constant * x[0] - p.friction * x[1]) / p.inertia_kg_m2,
                wd - x[1],
            );
            assert!((wheel::derivative(&p, &x, wd) - expected).norm() < 1e-12 * expected.norm());
        }
    }
}

#[test]
fn characteristic_polynomial_vanishes_at_the_eigenvalues() {
    for (_, p) in wheels() {
        let [a2, a1, a0] = wheel::characteristic_polynomial(&p);
        for l in wheel::eigenvalues(&p) {
            let val = l * l * l + l * l * a2 + l * a1 + Complex::new(a0, 0.0);
            let scale = l.norm().powi(3) + a2 * l.norm_sqr() + a1 * l.norm() + a0;
            assert!(val.norm() < 1e-12 * scale, "{val}");
        }
    }
}

#[test]
fn steady_state_is_an_equilibrium_and_is_reached() {
    for (name, p) in wheels() {
        assert!(
            (wheel::dc_gain(&p).unwrap() - 1.0).abs() < 1e-12,
            "{name}: W(0) = 1 (A.1.9)"
        );
        for &wd in &[10.0, 5.0, -3.0, 0.0] {
            let xs = wheel::steady_state(&p, wd);
            let f = wheel::derivative(&p, &xs, wd);
            let scale = wheel::state_matrix(&p).norm() * xs.norm() + 1.0;
            assert!(f.norm() < 1e-12 * scale, "{name}: ẋ at steady state {f}");
            assert_eq!(xs[1], wd);
            // From rest, 15 s (≈ 20 time constants of the slowest pole, −1.30 s⁻¹): A.1.9.
            let x = rk4::step_substeps(
                |x| wheel::derivative(&p, x, wd),
                &Vector3::zeros(),
                15.0,
                15_000,
            );
            assert!(
                (x[1] - wd).abs() < 1e-6 * (1.0 + wd.abs()),
                "{name}: ω = {} ≠ {wd}",
                x[1]
            );
            assert!(
                (x - xs).norm() < 1e-6 * (1.0 + xs.norm()),
                "{name}: {x} vs {xs}"
            );
        }
    }
}

#[test]
fn stability_bound_agrees_with_eigenvalues() {
    for (name, p) in wheels() {
        let bound = wheel::ki_stability_bound(&p);
        assert!(
            wheel::pi_is_stable(&p) && max_re(&p) < 0.0,
            "{name}: Table 3.2 gains are stable"
        );
        for &f in &[0.01, 0.3, 0.9, 0.99, 0.999] {
            let q = WheelParams { ki: f * bound, ..p };
            assert!(wheel::pi_is_stable(&q) && wheel::routh_hurwitz_stable(&q));
            assert!(max_re(&q) < 0.0, "{name}: K_i = {f}·bound should be stable");
        }
        for &f in &[1.001, 1.01, 1.5, 3.0, 10.0] {
            let q = WheelParams { ki: f * bound, ..p };
            assert!(!wheel::pi_is_stable(&q) && !wheel::routh_hurwitz_stable(&q));
            assert!(
                max_re(&q) > 0.0,
                "{name}: K_i = {f}·bound should be unstable"
            );
        }
        // At the bound a pair sits on the imaginary axis.
        let q = WheelParams { ki: bound, ..p };
        assert!(max_re(&q).abs() < 1e-9 * wheel::state_matrix(&q).norm());
        // A negative integral gain is unstable too.
        let q = WheelParams { ki: -0.5, ..p };
        assert!(!wheel::pi_is_stable(&q) && max_re(&q) > 0.0);
    }
}

proptest! {
    #[test]
    fn routh_hurwitz_matches_eigenvalues(scale in prop::array::uniform5(0.3..3.0_f64),
                                         kp in -0.6..1.0_f64, ki_frac in -0.2..2.0_f64) {
        let base = WheelParams::thesis_left();
        let mut p = WheelParams {
            resistance_ohm: base.resistance_ohm * scale[0],
            inductance_h: base.inductance_h * scale[1],
            motor_constant: base.motor_constant * scale[2],
            friction: 1e-3 * scale[3],
            inertia_kg_m2: base.inertia_kg_m2 * scale[4],
            kp,
            ki: 0.0,
        };
        p.ki = ki_frac * wheel::ki_stability_bound(&p);
        let m = max_re(&p);
        // Stay off the boundary, where eigenvalue round-off decides the sign.
        prop_assume!(m.abs() > 1e-6 * wheel::state_matrix(&p).norm());
        prop_assert_eq!(wheel::routh_hurwitz_stable(&p), m < 0.0);
        if p.kp > 0.0 {
            prop_assert_eq!(wheel::pi_is_stable(&p), m < 0.0);
        }
    }
}
