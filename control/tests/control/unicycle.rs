//! Unicycle (3.1.1), DDR2uni/uni2DDR (3.1.6) and the DDR kinematics (3.1.7) against closed
//! forms.

use std::f64::consts::PI;

use atoc_control::ddr::{DdrModel, DdrState, idx, pose_derivative};
use atoc_control::{rk4, unicycle};
use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;

const R: f64 = 0.034;
const D: f64 = 0.165;

/// RK4 of 3.1.1 under constant (v, ω) for `t` seconds in `n` steps.
fn rk4_unicycle(x0: &Vector3<f64>, v: f64, w: f64, t: f64, n: usize) -> Vector3<f64> {
    rk4::step_substeps(|x| unicycle::derivative(x, v, w), x0, t, n)
}

#[test]
fn constant_input_draws_the_circle() {
    for &(v, w, th0) in &[(0.255, 1.0303, 0.0), (1.2, -0.7, 2.0), (-0.4, 2.5, -1.0)] {
        let x0 = Vector3::new(0.3, -1.1, th0);
        let rho = v / w;
        let centre = unicycle::turning_center(&x0, v, w).unwrap();
        // Closed-form centre: p + ρ [−sin θ, cos θ].
        assert!(
            (centre - Vector2::new(0.3 - rho * th0.sin(), -1.1 + rho * th0.cos())).norm() < 1e-15
        );
        let period = 2.0 * PI / w.abs();
        let n = 2000;
        let h = period / n as f64;
        let mut x = x0;
        for k in 1..=n {
            x = rk4::step(|y| unicycle::derivative(y, v, w), &x, h);
            let exact = unicycle::exact_motion(&x0, v, w, k as f64 * h);
            // RK4's global error on this smooth problem is ~ (hω)⁴ ρ: far below 1e-9.
            assert!((x - exact).norm() < 1e-9 * (1.0 + rho.abs()), "k={k}");
            let dist = (Vector2::new(x[0], x[1]) - centre).norm();
            assert!((dist - rho.abs()).abs() < 1e-9 * (1.0 + rho.abs()));
        }
        // One period brings the pose back (heading advanced by exactly 2π).
        let back = unicycle::exact_motion(&x0, v, w, period);
        assert!((back[0] - x0[0]).abs() < 1e-12 && (back[1] - x0[1]).abs() < 1e-12);
        assert!((back[2] - x0[2] - 2.0 * PI * w.signum()).abs() < 1e-12);
        assert!((x[0] - x0[0]).abs() < 1e-9 && (x[1] - x0[1]).abs() < 1e-9);
        // Half a period puts it diametrically opposite.
        let half = unicycle::exact_motion(&x0, v, w, period / 2.0);
        let opposite = 2.0 * centre - Vector2::new(x0[0], x0[1]);
        assert!((Vector2::new(half[0], half[1]) - opposite).norm() < 1e-12);
    }
}

#[test]
fn exact_motion_solves_the_ode() {
    // Central differences of the closed form equal 3.1.1 at the same state.
    let x0 = Vector3::new(1.0, 2.0, 0.4);
    for &(v, w) in &[(0.5, 1.3), (0.5, 0.0), (0.5, 1e-7), (-1.0, -3.0)] {
        for &t in &[0.0, 0.7, 3.1] {
            let eps = 1e-5;
            let fd = (unicycle::exact_motion(&x0, v, w, t + eps)
                - unicycle::exact_motion(&x0, v, w, t - eps))
                / (2.0 * eps);
            let at = unicycle::exact_motion(&x0, v, w, t);
            assert!(
                (fd - unicycle::derivative(&at, v, w)).norm() < 1e-8,
                "v={v} w={w} t={t}"
            );
        }
    }
}

#[test]
fn exact_motion_is_continuous_at_zero_turn_rate() {
    // ρ = v/ω explodes as ω → 0; the closed form must still approach the straight line with
    // an O(ω) deviation (the sagitta v t² ω / 2), not a cancellation error.
    let x0 = Vector3::new(-0.2, 0.1, 1.0);
    let (v, t) = (2.0, 3.0);
    let line = unicycle::exact_motion(&x0, v, 0.0, t);
    for &w in &[1e-3, 1e-6, 1e-9, 1e-12, 1e-15] {
        let arc = unicycle::exact_motion(&x0, v, w, t);
        let sagitta = v * t * t * w / 2.0;
        let dev = (Vector2::new(arc[0] - line[0], arc[1] - line[1])).norm();
        assert!(
            (dev - sagitta).abs() < 1e-3 * sagitta + 1e-14,
            "w={w}: dev {dev}, sagitta {sagitta}"
        );
        // And RK4 of the ODE agrees.
        assert!((rk4_unicycle(&x0, v, w, t, 100) - arc).norm() < 1e-12);
    }
}

#[test]
fn no_turning_center_on_a_straight_line() {
    assert!(unicycle::turning_center(&Vector3::zeros(), 1.0, 0.0).is_none());
}

proptest! {
    #[test]
    fn uni2ddr_and_ddr2uni_are_inverse(v in -3.0..3.0_f64, w in -20.0..20.0_f64,
                                        r in 0.01..0.5_f64, d in 0.05..1.0_f64) {
        let wheels = unicycle::uni2ddr(v, w, r, d);
        let back = unicycle::ddr2uni(wheels[0], wheels[1], r, d);
        prop_assert!((back[0] - v).abs() <= 1e-12 * (1.0 + v.abs() + w.abs() * d));
        prop_assert!((back[1] - w).abs() <= 1e-12 * (1.0 + w.abs() + v.abs() / d));
        let uni = unicycle::ddr2uni(wheels[0], wheels[1], r, d);
        let again = unicycle::uni2ddr(uni[0], uni[1], r, d);
        prop_assert!((again - wheels).norm() <= 1e-12 * (1.0 + wheels.norm()));
    }

    #[test]
    fn ddr_kinematics_is_unicycle_after_ddr2uni(x in -5.0..5.0_f64, y in -5.0..5.0_f64,
                                                 th in -10.0..10.0_f64,
                                                 wr in -30.0..30.0_f64, wl in -30.0..30.0_f64) {
        // 3.1.7 (matrix form) = 3.1.1 ∘ 3.1.6.
        let pose = Vector3::new(x, y, th);
        let direct = pose_derivative(&pose, wr, wl, R, D);
        let vw = unicycle::ddr2uni(wr, wl, R, D);
        let composed = unicycle::derivative(&pose, vw[0], vw[1]);
        prop_assert!((direct - composed).norm() <= 1e-13 * (1.0 + composed.norm()));
        // The 9-state model's pose rows are the same kinematics.
        let m = DdrModel::thesis();
        let mut xi = DdrState::zeros();
        xi[idx::X] = x;
        xi[idx::Y] = y;
        xi[idx::THETA] = th;
        xi[idx::OMEGA_R] = wr;
        xi[idx::OMEGA_L] = wl;
        let f = m.derivative(&xi, &Vector2::zeros());
        prop_assert!((Vector3::new(f[0], f[1], f[2]) - direct).norm() <= 1e-13 * (1.0 + direct.norm()));
        prop_assert!((m.body_speeds(&xi) - vw).norm() <= 1e-13 * (1.0 + vw.norm()));
    }
}
