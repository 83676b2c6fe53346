//! One wheel under its PI speed loop: the linear system of A.1.4,
//! `ẋ = F x + G ω_d` with `x = [i, ω, e_i]`, from the motor (3.1.8) and the PI law (3.1.9):
//!
//! ```text
//! L di/dt = v − R i − KΦ ω,   J dω/dt = KΦ i − b ω,   v = K_p (ω_d − ω) + K_i e_i,   ė_i = ω_d − ω
//!
//!     ⎡ −R/L  −(KΦ+K_p)/L  K_i/L ⎤        ⎡ K_p/L ⎤
//! F = ⎢ KΦ/J     −b/J        0   ⎥,   G = ⎢   0   ⎥                         (A.1.4)
//!     ⎣   0       −1         0   ⎦        ⎣   1   ⎦
//! ```
//!
//! `det(λI − F) = λ³ + a₂λ² + a₁λ + a₀` with `a₂ = R/L + b/J`,
//! `a₁ = (R b + KΦ(KΦ+K_p))/(L J)`, `a₀ = KΦ K_i/(L J)` (A.1.6). Routh–Hurwitz: stable iff
//! `a₂, a₁, a₀ > 0` and `a₂ a₁ > a₀`, i.e. `K_i < (RJ + Lb)/KΦ · a₁` (A.1.7). The thesis
//! states `K_p > 0` for `a₁ > 0`; that is sufficient, the exact condition is
//! `KΦ(KΦ+K_p) + R b > 0` ([`routh_hurwitz_stable`]). The speed transfer
//! `W(s) = KΦ (K_i + s K_p) / (J L Δ(s))` has `W(0) = 1` (A.1.8–A.1.9): the wheel reaches ω_d.

use nalgebra::{Complex, Matrix3, Vector3};

use crate::params::WheelParams;

/// State matrix F of A.1.4.
pub fn state_matrix(p: &WheelParams) -> Matrix3<f64> {
    let (r, l, k, b, j) = (
        p.resistance_ohm,
        p.inductance_h,
        p.motor_constant,
        p.friction,
        p.inertia_kg_m2,
    );
    Matrix3::new(
        -r / l,
        -(k + p.kp) / l,
        p.ki / l,
        k / j,
        -b / j,
        0.0,
        0.0,
        -1.0,
        0.0,
    )
}

/// Input matrix G of A.1.4 (input: the desired wheel speed ω_d).
pub fn input_matrix(p: &WheelParams) -> Vector3<f64> {
    Vector3::new(p.kp / p.inductance_h, 0.0, 1.0)
}

/// Time derivative of the wheel state under a desired speed.
#[inline]
pub fn derivative(p: &WheelParams, x: &Vector3<f64>, omega_d: f64) -> Vector3<f64> {
    state_matrix(p) * x + input_matrix(p) * omega_d
}

/// Motor voltage commanded by the PI loop (A.1.2): `v = K_p (ω_d − ω) + K_i e_i`.
#[inline]
pub fn pi_voltage(p: &WheelParams, x: &Vector3<f64>, omega_d: f64) -> f64 {
    p.kp * (omega_d - x[1]) + p.ki * x[2]
}

/// Eigenvalues of F.
pub fn eigenvalues(p: &WheelParams) -> [Complex<f64>; 3] {
    let ev = state_matrix(p).complex_eigenvalues();
    [ev[0], ev[1], ev[2]]
}

/// Upper bound on K_i for stability given K_p (A.1.7, Routh–Hurwitz on A.1.6).
pub fn ki_stability_bound(p: &WheelParams) -> f64 {
    let (r, l, k, b, j) = (
        p.resistance_ohm,
        p.inductance_h,
        p.motor_constant,
        p.friction,
        p.inertia_kg_m2,
    );
    (r * j + l * b) / k * (r * b / (l * j) + k * (k + p.kp) / (l * j))
}

/// A.1.7: the PI loop is asymptotically stable iff `K_p > 0` and `0 < K_i < bound`.
pub fn pi_is_stable(p: &WheelParams) -> bool {
    p.kp > 0.0 && p.ki > 0.0 && p.ki < ki_stability_bound(p)
}

/// Coefficients `[a₂, a₁, a₀]` of the characteristic polynomial `λ³ + a₂λ² + a₁λ + a₀`
/// of F (A.1.6).
pub fn characteristic_polynomial(p: &WheelParams) -> [f64; 3] {
    let (r, l, k, b, j) = (
        p.resistance_ohm,
        p.inductance_h,
        p.motor_constant,
        p.friction,
        p.inertia_kg_m2,
    );
    [
        r / l + b / j,
        (r * b + k * (k + p.kp)) / (l * j),
        k * p.ki / (l * j),
    ]
}

/// Exact Routh–Hurwitz test on A.1.6 (all eigenvalues in the open left half-plane). Agrees
/// with [`pi_is_stable`] whenever `K_p > 0`; also covers `K_p ≤ 0` with `KΦ(KΦ+K_p) + Rb > 0`.
pub fn routh_hurwitz_stable(p: &WheelParams) -> bool {
    let [a2, a1, a0] = characteristic_polynomial(p);
    a2 > 0.0 && a1 > 0.0 && a0 > 0.0 && a2 * a1 > a0
}

/// DC gain `W(0)` of the speed loop, `ω / ω_d` at steady state (A.1.8): 1 whenever
/// `K_i ≠ 0`, computed here as `−[0 1 0] F⁻¹ G` (`None` if F is singular).
pub fn dc_gain(p: &WheelParams) -> Option<f64> {
    let x = state_matrix(p).lu().solve(&input_matrix(p))?;
    Some(-x[1])
}

/// Steady state reached under a constant ω_d (A.1.9): ω = ω_d, i balancing friction,
/// e_i holding the voltage that sustains it.
/// Needs `K_i ≠ 0` (otherwise e_i is undetermined and the result is not finite).
pub fn steady_state(p: &WheelParams, omega_d: f64) -> Vector3<f64> {
    let i = p.friction * omega_d / p.motor_constant;
    // From di/dt = 0 with ω = ω_d: R i + KΦ ω = K_i e_i (the proportional term vanishes).
    let e = (p.resistance_ohm * i + p.motor_constant * omega_d) / p.ki;
    Vector3::new(i, omega_d, e)
}
