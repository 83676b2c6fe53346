//! Second-order Butterworth low-pass, discretised by the bilinear transform with the cut-off
//! pre-warped so the digital filter is exactly −3 dB at `f_c`.
//!
//! Analog prototype `H(s) = Ω_c² / (s² + √2·Ω_c·s + Ω_c²)`; with `s = (2/T)(z−1)/(z+1)` and
//! `Ω_c = (2/T)·tan(π f_c T)`, writing `K = tan(π f_c T)` and `n = 1/(1 + √2K + K²)`:
//!
//! ```text
//! b₀ = K²n   b₁ = 2b₀   b₂ = b₀   a₁ = 2(K² − 1)n   a₂ = (1 − √2K + K²)n
//! H(z) = (b₀ + b₁z⁻¹ + b₂z⁻²) / (1 + a₁z⁻¹ + a₂z⁻²)
//! ```
//!
//! so `H(1) = 1` (DC gain) and, the bilinear map sending the digital frequency `f` to the
//! analog `(2/T)·tan(π f T)`, `|H(e^{j2πfT})| = 1/√(1 + (tan(πfT)/K)⁴)`. Both poles lie inside
//! the unit circle for every `0 < f_c < f_s/2` (the map sends the left half-plane inside it).
//! Realised in transposed direct form II.

use atoc_control::check::{InvalidValue, positive};
use nalgebra::Complex;

use super::error::CameraError;

/// A 2nd-order Butterworth low-pass biquad with its state.
#[derive(Debug, Clone, PartialEq)]
pub struct Butterworth2 {
    b: [f64; 3],
    a: [f64; 2],
    sample_rate_hz: f64,
    s1: f64,
    s2: f64,
}

impl Butterworth2 {
    /// Designs the filter; `0 < cutoff_hz < sample_rate_hz / 2`.
    pub fn new(cutoff_hz: f64, sample_rate_hz: f64) -> Result<Self, CameraError> {
        positive("sample_rate_hz", sample_rate_hz)?;
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < 0.5 * sample_rate_hz) {
            return Err(InvalidValue {
                field: "cutoff_hz".into(),
                value: cutoff_hz,
                expected: "in (0, sample_rate/2)",
            }
            .into());
        }
        let k = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
        let r2 = std::f64::consts::SQRT_2;
        let n = 1.0 / (1.0 + r2 * k + k * k);
        let b0 = k * k * n;
        Ok(Self {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * n, (1.0 - r2 * k + k * k) * n],
            sample_rate_hz,
            s1: 0.0,
            s2: 0.0,
        })
    }

    /// Numerator `[b₀, b₁, b₂]` and denominator `[a₁, a₂]` (a₀ = 1).
    pub fn coefficients(&self) -> ([f64; 3], [f64; 2]) {
        (self.b, self.a)
    }

    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// Sets the state to the steady state of a constant input `value`, so the output starts
    /// at `value` with no transient.
    pub fn reset(&mut self, value: f64) {
        let [_, b1, b2] = self.b;
        let [a1, a2] = self.a;
        self.s2 = (b2 - a2) * value;
        self.s1 = (b1 - a1) * value + self.s2;
    }

    /// One sample in, one sample out.
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let y = b0 * x + self.s1;
        self.s1 = b1 * x - a1 * y + self.s2;
        self.s2 = b2 * x - a2 * y;
        y
    }

    /// `H(e^{j2πf/f_s})`, the frequency response at `f_hz`.
    pub fn response(&self, f_hz: f64) -> Complex<f64> {
        let w = 2.0 * std::f64::consts::PI * f_hz / self.sample_rate_hz;
        let zi = Complex::new(w.cos(), -w.sin()); // z⁻¹
        let zi2 = zi * zi;
        let num = Complex::new(self.b[0], 0.0) + zi * self.b[1] + zi2 * self.b[2];
        let den = Complex::new(1.0, 0.0) + zi * self.a[0] + zi2 * self.a[1];
        num / den
    }

    /// The two poles, roots of `z² + a₁z + a₂`.
    pub fn poles(&self) -> [Complex<f64>; 2] {
        let [a1, a2] = self.a;
        let disc = Complex::new(a1 * a1 - 4.0 * a2, 0.0).sqrt();
        [(-a1 + disc) / 2.0, (-a1 - disc) / 2.0]
    }
}
