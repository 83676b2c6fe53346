//! The unicycle (3.1.1) and the maps between wheel speeds and (v, ω) (3.1.6).

use nalgebra::{Vector2, Vector3};

/// Unicycle state derivative (3.1.1), state `[x, y, θ]`, input `[v, ω]`.
#[inline]
pub fn derivative(state: &Vector3<f64>, v_mps: f64, omega_radps: f64) -> Vector3<f64> {
    let (s, c) = state[2].sin_cos();
    Vector3::new(v_mps * c, v_mps * s, omega_radps)
}

/// `DDR2uni` (3.1.6): wheel speeds `[ω_r, ω_l]` to `[v, ω]`.
#[inline]
pub fn ddr2uni(omega_r: f64, omega_l: f64, wheel_radius_m: f64, axle_length_m: f64) -> Vector2<f64> {
    Vector2::new(
        wheel_radius_m * (omega_r + omega_l) / 2.0,
        wheel_radius_m / axle_length_m * (omega_r - omega_l),
    )
}

/// `uni2DDR` (3.1.6): `[v, ω]` to wheel speeds `[ω_r, ω_l]`.
#[inline]
pub fn uni2ddr(v_mps: f64, omega_radps: f64, wheel_radius_m: f64, axle_length_m: f64) -> Vector2<f64> {
    let a = v_mps / wheel_radius_m;
    let b = axle_length_m * omega_radps / (2.0 * wheel_radius_m);
    Vector2::new(a + b, a - b)
}

/// Closed-form unicycle motion under constant (v, ω) for a time `t_s` (the circle, or the
/// straight line when ω = 0). Used as the exact reference in tests and by target prediction.
pub fn exact_motion(state: &Vector3<f64>, v_mps: f64, omega_radps: f64, t_s: f64) -> Vector3<f64> {
    let th = state[2];
    let th1 = th + omega_radps * t_s;
    if omega_radps.abs() < 1e-12 {
        let (s, c) = th.sin_cos();
        Vector3::new(state[0] + v_mps * t_s * c, state[1] + v_mps * t_s * s, th1)
    } else {
        let rho = v_mps / omega_radps;
        Vector3::new(
            state[0] + rho * (th1.sin() - th.sin()),
            state[1] - rho * (th1.cos() - th.cos()),
            th1,
        )
    }
}
