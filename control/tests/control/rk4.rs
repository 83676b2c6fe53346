//! RK4 (6.1.4), its stability interval (6.1.9) and the step bound (6.1.10).

use atoc_control::ddr::{DdrModel, DdrState, idx};
use atoc_control::rk4;
use nalgebra::{Complex, Vector1, Vector2};

fn r(z: f64) -> f64 {
    rk4::amplification(Complex::new(z, 0.0)).re
}

/// Real root of `z³ + 4z² + 12z + 24 = 0` (i.e. `(R(z) − 1)·24/z = 0`) by Cardano's formula.
fn cardano_limit() -> f64 {
    let (a, b, c) = (4.0_f64, 12.0_f64, 24.0_f64);
    let p = b - a * a / 3.0;
    let q = 2.0 * a.powi(3) / 27.0 - a * b / 3.0 + c;
    let disc = (q / 2.0).powi(2) + (p / 3.0).powi(3);
    assert!(disc > 0.0, "one real root");
    let t = (-q / 2.0 + disc.sqrt()).cbrt() + (-q / 2.0 - disc.sqrt()).cbrt();
    t - a / 3.0
}

#[test]
fn stability_interval_end() {
    let z = rk4::real_stability_limit();
    assert!(
        (z - cardano_limit()).abs() < 1e-12,
        "{z} vs {}",
        cardano_limit()
    );
    assert!((z + 2.785).abs() < 1e-3, "thesis value ≈ −2.78: {z}");
    // R is positive on the real axis: the interval ends where R = +1.
    assert!((r(z) - 1.0).abs() < 1e-12);
    for k in 1..1000 {
        let inside = z * k as f64 / 1000.0;
        assert!(r(inside).abs() < 1.0, "|R({inside})| ≥ 1");
        let outside = z - 10.0 * k as f64 / 1000.0;
        assert!(r(outside).abs() > 1.0, "|R({outside})| ≤ 1");
    }
}

#[test]
fn one_step_matches_the_stability_function() {
    // One RK4 step of ẏ = λy multiplies by R(hλ) (6.1.7).
    for &(l, h) in &[(-1.0, 0.5), (-30.0, 0.09), (2.0, 0.1)] {
        let y = rk4::step(|y: &Vector1<f64>| y * l, &Vector1::new(1.0), h);
        assert!((y[0] - r(l * h)).abs() < 1e-14);
    }
}

#[test]
fn time_dependent_step_integrates_cubics_exactly() {
    // RK4 on ẏ = f(t) is Simpson's rule: exact for cubic f, not for quartic f.
    let cubic = rk4::step_time(
        |t, _: &Vector1<f64>| Vector1::new(4.0 * t.powi(3) - t),
        0.3,
        &Vector1::new(0.0),
        0.7,
    );
    let exact = |t: f64| t.powi(4) - t * t / 2.0;
    assert!((cubic[0] - (exact(1.0) - exact(0.3))).abs() < 1e-14);
    let quartic = rk4::step_time(
        |t, _: &Vector1<f64>| Vector1::new(5.0 * t.powi(4)),
        0.0,
        &Vector1::new(0.0),
        1.0,
    );
    assert!((quartic[0] - 1.0).abs() > 1e-3);
}

#[test]
fn complex_eigenvalues_need_the_exact_criterion() {
    // The stability region is not the disk |z| < 2.785: at 122.7° it ends near |z| = 2.616.
    let dir = Complex::from_polar(1.0, 122.7_f64.to_radians());
    assert!(rk4::amplification(dir * 2.7).norm() > 1.0);
    let l = [dir * 100.0];
    let thesis = rk4::max_stable_step(&l);
    let exact = rk4::max_stable_step_exact(&l);
    assert!(exact < thesis);
    assert!(!rk4::is_stable_step(thesis * 0.999, &l));
    assert!(rk4::is_stable_step(exact * 0.999, &l) && !rk4::is_stable_step(exact * 1.001, &l));
    // On the real axis the two agree.
    let real = [Complex::new(-40.0, 0.0), Complex::new(-3.0, 0.0)];
    assert!((rk4::max_stable_step(&real) - rk4::max_stable_step_exact(&real)).abs() < 1e-12);
    // On the imaginary axis the limit is 2√2/|λ|.
    let imag = [Complex::new(0.0, 10.0)];
    assert!((rk4::max_stable_step_exact(&imag) - 8.0_f64.sqrt() / 10.0).abs() < 1e-9);
}

#[test]
fn thesis_sample_time_meets_the_bound() {
    let m = DdrModel::thesis();
    let ev = m.eigenvalues();
    assert_eq!(
        ev.iter().filter(|l| l.norm() == 0.0).count(),
        3,
        "pose integrators"
    );
    let max_abs = ev.iter().map(|l| l.norm()).fold(0.0, f64::max);
    let t_max = 2.785293563405 / max_abs;
    assert!(
        (m.max_stable_step_s() - t_max).abs() < 1e-9,
        "{} vs {t_max}",
        m.max_stable_step_s()
    );
    // 6.1.10 on |λ| and the exact complex criterion both accept Ts = 0.04 s (8.2).
    let ts = 0.04;
    assert!(ts < m.max_stable_step_s());
    assert!(rk4::is_stable_step(ts, &ev));
    assert_eq!(m.substeps_for(ts), 1);
    let exact = m.max_stable_step_exact_s();
    assert!(exact >= m.max_stable_step_s());
    assert!(rk4::is_stable_step(exact * 0.999, &ev) && !rk4::is_stable_step(exact * 1.001, &ev));
}

#[test]
fn repeated_steps_decay_below_the_limit_and_grow_above() {
    // Independent of the eigenvalue computation: iterate the actual DDR step with zero input
    // from a perturbed wheel state.
    let m = DdrModel::thesis();
    let limit = m.max_stable_step_exact_s();
    let mut x0 = DdrState::zeros();
    x0[idx::I_R] = 0.5;
    x0[idx::OMEGA_R] = 1.0;
    x0[idx::E_R] = -0.3;
    x0[idx::I_L] = -0.4;
    x0[idx::OMEGA_L] = 2.0;
    x0[idx::E_L] = 0.2;
    let wheel_norm = |x: &DdrState| x.rows(3, 6).norm();
    let run = |h: f64| {
        let mut x = x0;
        for _ in 0..3000 {
            x = m.step_unchecked(&x, &Vector2::zeros(), h, 1);
        }
        wheel_norm(&x)
    };
    assert!(run(0.98 * limit) < 1e-3 * wheel_norm(&x0));
    assert!(run(1.02 * limit) > 1e3 * wheel_norm(&x0));
}

#[test]
fn substep_count_covers_the_step() {
    for &(dt, max) in &[
        (0.04, 0.05),
        (0.05, 0.05),
        (0.051, 0.05),
        (0.5, 0.05),
        (1.0, 0.03),
    ] {
        let n = rk4::substeps_for(dt, max);
        assert!(dt / n as f64 <= max * (1.0 + 1e-15));
        assert!(n == 1 || dt / (n - 1) as f64 > max, "fewest substeps");
    }
    assert_eq!(rk4::substeps_for(1.0, f64::INFINITY), 1);
}
