//! Wheel encoders: quantized wheel angles, optionally noisy.
//!
//! `counts = ⌊φ · N / 2π + σ n⌋` with N counts per revolution, `n ~ N(0, 1)` drawn by
//! Box–Muller from a seeded ChaCha8 stream (portable: built only from `next_u64`), σ in
//! counts. With σ = 0 the reading is the floor of the true angle: within one count of it.

use rand::RngCore;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// One encoder sample of one robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EncoderReading {
    /// Index of the robot in the world config.
    pub robot: usize,
    /// Simulated time of the sample \[ns\].
    pub t_ns: u64,
    /// Right and left counts (signed, cumulative since start).
    pub counts: [i64; 2],
    /// The counts as angles, `counts · 2π / N` \[rad\].
    pub angle_rad: [f64; 2],
}

/// `(0, 1]` uniform from the top 53 bits (never 0, so the log below is finite).
fn open_unit(rng: &mut ChaCha8Rng) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal sample (Box–Muller, one of the pair).
pub fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = open_unit(rng);
    let u2 = open_unit(rng);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Quantize one angle.
pub fn quantize(angle_rad: f64, counts_per_rev: u32, noise_counts: f64) -> i64 {
    let c = angle_rad * f64::from(counts_per_rev) / std::f64::consts::TAU + noise_counts;
    c.floor() as i64
}

/// Angle of a count.
pub fn count_angle(counts: i64, counts_per_rev: u32) -> f64 {
    counts as f64 * std::f64::consts::TAU / f64::from(counts_per_rev)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn quantization_is_within_one_count() {
        let n = 4096;
        for k in -500..500 {
            let a = k as f64 * 0.0137;
            let c = quantize(a, n, 0.0);
            let exact = a * f64::from(n) / std::f64::consts::TAU;
            assert!(exact - (c as f64) >= 0.0 && exact - (c as f64) < 1.0);
            assert!((count_angle(c, n) - a).abs() <= std::f64::consts::TAU / f64::from(n));
        }
    }

    #[test]
    fn normal_samples_have_unit_moments() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        // Standard errors: 1/√n ≈ 0.007 for the mean, √(2/n) ≈ 0.01 for the variance.
        assert!(mean.abs() < 0.035, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "variance {var}");
    }
}
