//! The unicycle (3.1.1) and the maps between wheel speeds and (v, ω) (3.1.6).
//!
//! ```text
//! ẋ = v cos θ,  ẏ = v sin θ,  θ̇ = ω                                   (3.1.1)
//! v = r (ω_r + ω_l)/2,  ω = r/d (ω_r − ω_l)                            (3.1.6, DDR2uni)
//! ω_r = v/r + dω/(2r),  ω_l = v/r − dω/(2r)                            (3.1.6, uni2DDR)
//! ```
//!
//! Under constant (v, ω ≠ 0) the unicycle runs on a circle of radius `ρ = v/ω` about
//! `c = p + ρ [−sin θ, cos θ]`, with period `2π/|ω|`.

use nalgebra::{Vector2, Vector3};

/// Unicycle state derivative (3.1.1), state `[x, y, θ]`, input `[v, ω]`.
#[inline]
pub fn derivative(state: &Vector3<f64>, v_mps: f64, omega_radps: f64) -> Vector3<f64> {
    let (s, c) = state[2].sin_cos();
    Vector3::new(v_mps * c, v_mps * s, omega_radps)
}

/// `DDR2uni` (3.1.6): wheel speeds `[ω_r, ω_l]` to `[v, ω]`.
#[inline]
pub fn ddr2uni(
    omega_r: f64,
    omega_l: f64,
    wheel_radius_m: f64,
    axle_length_m: f64,
) -> Vector2<f64> {
    Vector2::new(
        wheel_radius_m * (omega_r + omega_l) / 2.0,
        wheel_radius_m / axle_length_m * (omega_r - omega_l),
    )
}

/// `uni2DDR` (3.1.6): `[v, ω]` to wheel speeds `[ω_r, ω_l]`.
#[inline]
pub fn uni2ddr(
    v_mps: f64,
    omega_radps: f64,
    wheel_radius_m: f64,
    axle_length_m: f64,
) -> Vector2<f64> {
    let a = v_mps / wheel_radius_m;
    let b = axle_length_m * omega_radps / (2.0 * wheel_radius_m);
    Vector2::new(a + b, a - b)
}

/// `sin(a)/a`, with its Taylor series near 0 where the quotient loses digits.
#[inline]
fn sinc(a: f64) -> f64 {
    if a.abs() < 1e-4 {
        1.0 - a * a / 6.0
    } else {
        a.sin() / a
    }
}

/// Closed-form unicycle motion under constant (v, ω) for a time `t_s` (the circle, or the
/// straight line when ω = 0). Used as the exact reference in tests and by target prediction.
///
/// Written as the chord `v t · sinc(ωt/2)` along the mean heading `θ + ωt/2`, which equals
/// `ρ (sin θ₁ − sin θ, cos θ − cos θ₁)` but stays exact as ω → 0 (no `v/ω` cancellation).
pub fn exact_motion(state: &Vector3<f64>, v_mps: f64, omega_radps: f64, t_s: f64) -> Vector3<f64> {
    let half = 0.5 * omega_radps * t_s;
    let chord = v_mps * t_s * sinc(half);
    let (s, c) = (state[2] + half).sin_cos();
    Vector3::new(
        state[0] + chord * c,
        state[1] + chord * s,
        state[2] + omega_radps * t_s,
    )
}

/// Centre of the circle run under constant (v, ω) from `state`: `p + (v/ω) [−sin θ, cos θ]`.
/// `None` for ω = 0 (a straight line) or non-finite results.
pub fn turning_center(state: &Vector3<f64>, v_mps: f64, omega_radps: f64) -> Option<Vector2<f64>> {
    if omega_radps == 0.0 {
        return None;
    }
    let rho = v_mps / omega_radps;
    let (s, c) = state[2].sin_cos();
    let centre = Vector2::new(state[0] - rho * s, state[1] + rho * c);
    centre.iter().all(|v| v.is_finite()).then_some(centre)
}
