//! One wheel under its PI speed loop: the linear system of A.1.4,
//! `ẋ = F x + G ω_d` with `x = [i, ω, e_i]`.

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

/// Steady state reached under a constant ω_d (A.1.9): ω = ω_d, i balancing friction,
/// e_i holding the voltage that sustains it.
pub fn steady_state(p: &WheelParams, omega_d: f64) -> Vector3<f64> {
    let i = p.friction * omega_d / p.motor_constant;
    // From di/dt = 0 with ω = ω_d: R i + KΦ ω = K_i e_i (the proportional term vanishes).
    let e = (p.resistance_ohm * i + p.motor_constant * omega_d) / p.ki;
    Vector3::new(i, omega_d, e)
}
