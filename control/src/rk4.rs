//! Four-stage Runge–Kutta (6.1.4), its stability interval (6.1.9) and the substepped step
//! of Algorithm 1 (6.1.11–6.1.12).

use nalgebra::{Complex, SVector};

/// One RK4 step of `ẏ = f(y)` (autonomous: inputs are held over the step) with step `h`.
#[inline]
pub fn step<const N: usize>(
    f: impl Fn(&SVector<f64, N>) -> SVector<f64, N>,
    y: &SVector<f64, N>,
    h: f64,
) -> SVector<f64, N> {
    let k1 = f(y) * h;
    let k2 = f(&(y + k1 * 0.5)) * h;
    let k3 = f(&(y + k2 * 0.5)) * h;
    let k4 = f(&(y + k3)) * h;
    y + (k1 + k2 * 2.0 + k3 * 2.0 + k4) / 6.0
}

/// Algorithm 1: advance by `dt` in `substeps` equal RK4 steps.
pub fn step_substeps<const N: usize>(
    f: impl Fn(&SVector<f64, N>) -> SVector<f64, N>,
    y: &SVector<f64, N>,
    dt: f64,
    substeps: usize,
) -> SVector<f64, N> {
    let n = substeps.max(1);
    let h = dt / n as f64;
    let mut y = *y;
    for _ in 0..n {
        y = step(&f, &y, h);
    }
    y
}

/// RK4 stability function `R(z) = 1 + z + z²/2 + z³/6 + z⁴/24` (6.1.7): one step of
/// `ẏ = λ y` multiplies y by `R(hλ)`.
#[inline]
pub fn amplification(z: Complex<f64>) -> Complex<f64> {
    let one = Complex::new(1.0, 0.0);
    one + z * (one + z * (one / 2.0 + z * (one / 6.0 + z / 24.0)))
}

/// Left end of the real stability interval of 6.1.9: the negative root of `R(z) = −1`
/// (≈ −2.785; the thesis rounds it to −2.78). Computed by bisection on `R(z) + 1`.
pub fn real_stability_limit() -> f64 {
    let g = |z: f64| 2.0 + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0;
    // g(−3) > 0 and g(−2.5) < 0 bracket the root.
    let (mut lo, mut hi) = (-3.0_f64, -2.5_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The step bound of 6.1.10, `T_max = 2.785 / max|λ|`, for a set of eigenvalues.
/// Eigenvalues at the origin (integrators) do not limit the step and are ignored.
pub fn max_stable_step(eigenvalues: &[Complex<f64>]) -> f64 {
    let max_abs = eigenvalues
        .iter()
        .map(|l| l.norm())
        .filter(|a| *a > 1e-12)
        .fold(0.0_f64, f64::max);
    if max_abs == 0.0 {
        f64::INFINITY
    } else {
        -real_stability_limit() / max_abs
    }
}

/// True when `|R(hλ)| < 1` for every eigenvalue off the origin: the exact criterion for
/// complex eigenvalues, of which 6.1.10 is the real-axis version.
pub fn is_stable_step(h: f64, eigenvalues: &[Complex<f64>]) -> bool {
    eigenvalues
        .iter()
        .filter(|l| l.norm() > 1e-12)
        .all(|l| amplification(*l * h).norm() < 1.0)
}

/// Fewest equal substeps splitting `dt` so that each substep is within `max_step`.
pub fn substeps_for(dt: f64, max_step: f64) -> usize {
    if !max_step.is_finite() || dt <= max_step {
        1
    } else {
        (dt / max_step).ceil() as usize
    }
}
