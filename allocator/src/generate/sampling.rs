//! Seeded draws: one portable ChaCha8 stream per episode, point and split, and the
//! distributions drawn from them.

use atoc_control::DdrParams;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Domain tags of the seeded streams (8 bytes each: part of the ChaCha key).
pub(super) const TAG_RANDOM: &[u8; 8] = b"random\0\0";
pub(super) const TAG_EDUCATED: &[u8; 8] = b"educated";
pub(super) const TAG_SPLIT: &[u8; 8] = b"split\0\0\0";

/// The ChaCha8 stream of `(seed, tag, index)`: key = seed ‖ tag ‖ index ‖ 0 (little-endian),
/// so every episode, point and the split draw from their own portable stream.
pub(super) fn stream(seed: u64, tag: &[u8; 8], index: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(tag);
    key[16..24].copy_from_slice(&index.to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

/// Uniform in `[lo, hi)` (`lo` when the interval is empty): no panicking range constructor.
pub(super) fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

pub(super) fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample::<f64, _>(StandardNormal)
}

/// `mean + N(0, diag(sigma²))`, one standard normal per element in order.
pub(super) fn perturbed<const N: usize>(
    mut mean: [f64; N],
    sigma: &[f64; N],
    rng: &mut ChaCha8Rng,
) -> [f64; N] {
    for (v, s) in mean.iter_mut().zip(sigma) {
        *v += s * normal(rng);
    }
    mean
}

/// The friction-balancing currents 7.1.8, `i = ω b/KΦ`, right and left.
pub fn balancing_currents_a(ddr: &DdrParams, omega_r_radps: f64, omega_l_radps: f64) -> [f64; 2] {
    [
        omega_r_radps * ddr.right.friction / ddr.right.motor_constant,
        omega_l_radps * ddr.left.friction / ddr.left.motor_constant,
    ]
}
