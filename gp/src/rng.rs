//! Seeded randomness (ChaCha8, portable across platforms and versions).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A generator from a seed and a stream tag, so independent uses of one seed do not overlap.
pub(crate) fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// A standard normal draw (Box–Muller).
pub(crate) fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// `k` distinct indices out of `0..n`, in increasing order (partial Fisher–Yates).
pub(crate) fn subset(n: usize, k: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let k = k.min(n);
    if k == n {
        return (0..n).collect();
    }
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..k {
        let j = rng.random_range(i..n);
        idx.swap(i, j);
    }
    idx.truncate(k);
    idx.sort_unstable();
    idx
}

/// Stream tags.
pub(crate) mod stream {
    pub const FIT_SUBSET: u64 = 1;
    pub const RESTARTS: u64 = 2;
    pub const INDUCING: u64 = 3;
}
