//! The 9-state DDR (5.1.1–5.1.2) and Algorithm 1 against closed forms.

use std::f64::consts::PI;

use atoc_control::ddr::{DdrModel, DdrState, MAX_SUBSTEPS, idx};
use atoc_control::{DdrParams, ModelError, unicycle, wheel};
use nalgebra::{Complex, DMatrix, Vector2, Vector3};

fn pose(x: &DdrState) -> Vector3<f64> {
    Vector3::new(x[idx::X], x[idx::Y], x[idx::THETA])
}

/// Wheel blocks at their steady states for set-points `u`, pose as given.
fn steady(m: &DdrModel, pose: Vector3<f64>, u: &Vector2<f64>) -> DdrState {
    let r = wheel::steady_state(&m.params.right, u[0]);
    let l = wheel::steady_state(&m.params.left, u[1]);
    DdrState::from([
        pose[0], pose[1], pose[2], r[0], r[1], r[2], l[0], l[1], l[2],
    ])
}

/// Circumcentre of three points: an estimate of the circle centre independent of the state.
fn circumcentre(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>) -> Vector2<f64> {
    let d = 2.0 * (a.x * (b.y - c.y) + b.x * (c.y - a.y) + c.x * (a.y - b.y));
    let (a2, b2, c2) = (a.norm_squared(), b.norm_squared(), c.norm_squared());
    Vector2::new(
        (a2 * (b.y - c.y) + b2 * (c.y - a.y) + c2 * (a.y - b.y)) / d,
        (a2 * (c.x - b.x) + b2 * (a.x - c.x) + c2 * (b.x - a.x)) / d,
    )
}

#[test]
fn figure_3_6_circle_with_shifted_centre() {
    // Table 3.2, ω_d = 10 rad/s right and 5 rad/s left, from rest at the origin.
    let m = DdrModel::thesis();
    let p = DdrParams::thesis();
    let u = Vector2::new(10.0, 5.0);
    let vw = unicycle::ddr2uni(u[0], u[1], p.wheel_radius_m, p.axle_length_m);
    let rho = vw[0] / vw[1];
    let period = 2.0 * PI / vw[1];
    // The unicycle started at rest with the same steady speeds.
    let uni_centre = unicycle::turning_center(&Vector3::zeros(), vw[0], vw[1]).unwrap();

    // 20 s lets the slowest wheel mode (−1.30 s⁻¹) decay by e⁻²⁶.
    let h = 1e-3;
    let mut x = DdrState::zeros();
    for _ in 0..20_000 {
        x = m.step_unchecked(&x, &u, h, 1);
    }
    let centre = unicycle::turning_center(&pose(&x), vw[0], vw[1]).unwrap();
    // Over the next period the DDR stays on the unicycle's circle about that centre...
    let n = (period / h).round() as usize;
    let mut pts = Vec::new();
    for k in 0..n {
        x = m.step_unchecked(&x, &u, h, 1);
        let q = Vector2::new(x[idx::X], x[idx::Y]);
        assert!(
            ((q - centre).norm() - rho).abs() < 1e-8,
            "k={k}: off the circle"
        );
        if k % (n / 3) == 0 {
            pts.push(q);
        }
    }
    assert!(
        (m.body_speeds(&x) - vw).norm() < 1e-9,
        "wheels at their steady speeds"
    );
    let cc = circumcentre(pts[0], pts[1], pts[2]);
    assert!((cc - centre).norm() < 1e-8, "circumcentre {cc} vs {centre}");
    // ...but the wheels' transient has moved the centre (Fig. 3.6a): by several cm here,
    // while a wrong centre would show up as an error of ~1e-8 above.
    let shift = (centre - uni_centre).norm();
    assert!(
        shift > 0.01 && shift < 2.0 * rho,
        "shift {shift} m, radius {rho} m"
    );
}

#[test]
fn rk4_error_shrinks_as_h_to_the_fourth() {
    // The DDR from rest under (10, 5) rad/s over 1 s; reference with h = 1e-5 s.
    let m = DdrModel::thesis();
    let u = Vector2::new(10.0, 5.0);
    let x0 = DdrState::zeros();
    let reference = m.step_unchecked(&x0, &u, 1.0, 100_000);
    let err =
        |h: f64| (m.step_unchecked(&x0, &u, 1.0, (1.0 / h).round() as usize) - reference).norm();
    let (e1, e2, e3) = (err(0.02), err(0.01), err(0.005));
    for ratio in [e1 / e2, e2 / e3] {
        assert!(
            (14.0..18.5).contains(&ratio),
            "error ratio {ratio} (order {:.2})",
            ratio.log2()
        );
    }
}

#[test]
fn eigenvalues_match_a_finite_difference_jacobian() {
    let m = DdrModel::thesis();
    let x = DdrState::from([0.3, -0.2, 0.8, 0.5, 6.0, 1.0, -0.2, 3.0, 2.0]);
    let u = Vector2::new(4.0, -2.0);
    let mut jac = DMatrix::zeros(9, 9);
    for j in 0..9 {
        let mut d = DdrState::zeros();
        d[j] = 1e-6;
        let col = (m.derivative(&(x + d), &u) - m.derivative(&(x - d), &u)) / 2e-6;
        jac.set_column(j, &col);
    }
    let mut fd: Vec<Complex<f64>> = jac.complex_eigenvalues().iter().copied().collect();
    let mut ev = m.eigenvalues();
    let key =
        |l: &Complex<f64>| (l.re * 1e6).round() as i64 * 1_000_000 + (l.im * 1e3).round() as i64;
    fd.sort_by_key(key);
    ev.sort_by_key(key);
    for (a, b) in fd.iter().zip(&ev) {
        assert!((a - b).norm() < 1e-4, "{a} vs {b}");
    }
}

#[test]
fn long_steps_are_split_and_stay_accurate() {
    // Algorithm 1: a step past T_max becomes ⌈dt/(T_max/2)⌉ substeps, each inside the bound.
    // Case: a set-point jump from a steady state, which excites the fastest wheel modes.
    let m = DdrModel::thesis();
    let t_max = m.max_stable_step_s();
    let u0 = Vector2::new(6.0, 4.0);
    let u1 = Vector2::new(8.0, 2.0);
    let x0 = steady(&m, Vector3::new(0.1, 0.2, 0.3), &u0);
    assert_eq!(m.substeps_for(0.999 * t_max), 1);
    for &k in &[1.01, 1.5, 2.0, 3.0, 4.0, 7.3, 10.0, 25.0] {
        let dt = k * t_max;
        let n = m.substeps_for(dt);
        assert_eq!(n, (2.0 * k).ceil() as usize);
        assert!(dt / n as f64 <= t_max / 2.0 * (1.0 + 1e-15));
        let split = m.step(&x0, &u1, dt).unwrap();
        assert_eq!(split, m.step_unchecked(&x0, &u1, dt, n));
        let reference = m.step_unchecked(&x0, &u1, dt, 20_000);
        let change = (reference - x0).norm();
        let err = (split - reference).norm();
        let pose_err = (pose(&split) - pose(&reference)).norm();
        assert!(err < 0.02 * change, "k={k}: error {err} vs change {change}");
        assert!(pose_err < 1e-4, "k={k}: pose error {pose_err}");
        // Finer substeps converge to the reference (RK4 order: ≥ 16× per halving, in band).
        let fine = m.step_within(&x0, &u1, dt, t_max / 8.0).unwrap();
        assert!((fine - reference).norm() < 1e-4 * change, "k={k}");
        // One unsplit RK4 step of the same length is useless past the bound...
        let unsplit = m.step_unchecked(&x0, &u1, dt, 1);
        if k >= 2.0 {
            assert!((unsplit - reference).norm() > 10.0 * change, "k={k}");
        }
        // ...and so, for the wheel modes, are substeps at the bound itself.
        if k == k.round() {
            let at_bound = m.step_unchecked(&x0, &u1, dt, k as usize);
            assert!((at_bound - reference).norm() > 10.0 * err, "k={k}");
        }
    }
}

#[test]
fn bad_steps_and_inputs_are_typed_errors() {
    let m = DdrModel::thesis();
    let x = DdrState::zeros();
    let u = Vector2::new(1.0, 1.0);
    for dt in [
        0.0,
        -0.04,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1.01 * MAX_SUBSTEPS as f64 * m.max_stable_step_s() / 2.0,
    ] {
        assert!(
            matches!(m.step(&x, &u, dt), Err(ModelError::BadStep(_))),
            "dt = {dt}"
        );
    }
    let mut bad = x;
    bad[idx::OMEGA_L] = f64::NAN;
    assert!(matches!(
        m.step(&bad, &u, 0.04),
        Err(ModelError::NonFinite { .. })
    ));
    assert!(matches!(
        m.step(&x, &Vector2::new(f64::INFINITY, 0.0), 0.04),
        Err(ModelError::NonFinite { .. })
    ));
    for h in [0.0, -1.0, f64::NAN] {
        assert!(matches!(
            m.step_within(&x, &u, 0.04, h),
            Err(ModelError::BadStep(_))
        ));
    }
    assert!(matches!(
        m.step_within(&x, &u, 1e6, 1e-9),
        Err(ModelError::BadStep(_))
    ));
    let mut p = DdrParams::thesis();
    p.left.inductance_h = 0.0;
    assert!(matches!(DdrModel::new(p), Err(ModelError::BadParams(_))));
    p = DdrParams::thesis();
    p.axle_length_m = f64::NAN;
    assert!(matches!(DdrModel::new(p), Err(ModelError::BadParams(_))));
}
