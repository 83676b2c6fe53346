//! Four-stage Runge–Kutta (6.1.4), its stability interval (6.1.9) and the substepped step
//! of Algorithm 1 (6.1.11–6.1.12).
//!
//! One step of `ẏ = λ y` multiplies y by the stability function
//! `R(z) = 1 + z + z²/2 + z³/6 + z⁴/24`, `z = hλ` (6.1.7). On the real axis `R` is the
//! degree-4 Taylor polynomial of `eᶻ`, which is positive everywhere, so the end of the real
//! stability interval (6.1.9) is where `R(z) = +1` (not −1): `z* ≈ −2.785293563` (the thesis
//! rounds it to −2.78). For real negative eigenvalues the bound of 6.1.10 is then exactly
//! `T_max = −z* / max|λ|`.
//!
//! For complex eigenvalues the stability region is not a disk: along the ray at ~122.7° its
//! boundary is only at `|z| ≈ 2.616`, so `−z*/|λ|` can exceed the true limit.
//! [`max_stable_step_exact`] finds the exact limit ray by ray; [`max_stable_step`] is the
//! thesis formula.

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

/// One RK4 step (6.1.4) of a non-autonomous `ẏ = f(t, y)` from time `t`.
#[inline]
pub fn step_time<const N: usize>(
    f: impl Fn(f64, &SVector<f64, N>) -> SVector<f64, N>,
    t: f64,
    y: &SVector<f64, N>,
    h: f64,
) -> SVector<f64, N> {
    let k1 = f(t, y) * h;
    let k2 = f(t + 0.5 * h, &(y + k1 * 0.5)) * h;
    let k3 = f(t + 0.5 * h, &(y + k2 * 0.5)) * h;
    let k4 = f(t + h, &(y + k3)) * h;
    y + (k1 + k2 * 2.0 + k3 * 2.0 + k4) / 6.0
}

/// Algorithm 1: advance by `dt` in `substeps` equal RK4 steps (0 is treated as 1).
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

/// Left end of the real stability interval of 6.1.9: the negative root of `R(z) = 1`
/// (≈ −2.785293563). Computed by bisection on `R(z) − 1`, which is positive at −3 and
/// negative at −2.5.
pub fn real_stability_limit() -> f64 {
    let g = |z: f64| z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)));
    let (mut lo, mut hi) = (-3.0_f64, -2.5_f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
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
/// Exact for real eigenvalues; for complex ones it may exceed the true limit (see the module
/// docs), so callers that need a guarantee take the minimum with [`max_stable_step_exact`].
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

/// Radius where the ray `r·e^{iα}` (unit direction `dir`, `Re dir ≤ 0`) first leaves the RK4
/// stability region `|R(z)| < 1`. The region lies within `|z| < 3.3` (beyond, `|z|⁴/24`
/// dominates), so a scan to 4 followed by bisection finds the first crossing.
fn boundary_radius(dir: Complex<f64>) -> f64 {
    const SCAN: f64 = 1e-2;
    let outside = |r: f64| amplification(dir * r).norm() >= 1.0;
    let mut r0 = 0.0;
    let mut r1 = SCAN;
    while r1 < 4.0 && !outside(r1) {
        r0 = r1;
        r1 += SCAN;
    }
    for _ in 0..60 {
        let mid = 0.5 * (r0 + r1);
        if outside(mid) {
            r1 = mid;
        } else {
            r0 = mid;
        }
    }
    r0
}

/// Exact RK4 step limit for a linear system: the largest `h` with `|R(hλ)| ≤ 1` for every
/// eigenvalue with `Re λ ≤ 0` (off the origin). Eigenvalues with `Re λ > 0` are modes that
/// grow in continuous time too; no step reproduces decay there, so they are ignored.
pub fn max_stable_step_exact(eigenvalues: &[Complex<f64>]) -> f64 {
    eigenvalues
        .iter()
        .filter(|l| l.norm() > 1e-12 && l.re <= 0.0)
        .map(|l| boundary_radius(*l / l.norm()) / l.norm())
        .fold(f64::INFINITY, f64::min)
}

/// True when `|R(hλ)| < 1` for every eigenvalue off the origin: the exact criterion for
/// complex eigenvalues, of which 6.1.10 is the real-axis version.
pub fn is_stable_step(h: f64, eigenvalues: &[Complex<f64>]) -> bool {
    eigenvalues
        .iter()
        .filter(|l| l.norm() > 1e-12)
        .all(|l| amplification(*l * h).norm() < 1.0)
}

/// Fewest equal substeps splitting `dt` so that each substep is within `max_step` (at least
/// 1; a NaN `dt` gives 1, the float-to-int cast saturates for huge ratios).
pub fn substeps_for(dt: f64, max_step: f64) -> usize {
    if !max_step.is_finite() || dt <= max_step {
        1
    } else {
        ((dt / max_step).ceil() as usize).max(1)
    }
}
