//! Summary statistics of measured samples.

/// Nearest-rank percentile (`q` in (0, 1]); NaN for no data. The benchmark's Python peers
/// use the same definition, so their figures compare.
pub fn percentile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut s: Vec<f64> = values.to_vec();
    s.sort_by(f64::total_cmp);
    percentile_sorted(&s, q)
}

/// [`percentile`] of data already sorted ascending.
pub fn percentile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Samples one [`Samples`] keeps for its percentiles: 5.5 min of one sample per period at
/// T_s = 0.04 s (the percentiles of a shorter run are exact), 64 KiB; past that, ≥ 4096
/// evenly spread samples put p99 within a few ranks.
pub const SAMPLES_KEPT: usize = 1 << 13;

/// One quantity over a run, in bounded memory: count, mean and max are exact; percentiles are
/// exact while at most [`SAMPLES_KEPT`] samples came, and past that come from every
/// `stride`-th sample (the stride doubles whenever the kept ones fill up, so they stay evenly
/// spread over the whole run). A robot that runs for days keeps a fixed footprint.
#[derive(Debug, Clone)]
pub struct Samples {
    kept: Vec<f64>,
    stride: u64,
    count: u64,
    sum: f64,
    max: f64,
}

impl Default for Samples {
    fn default() -> Self {
        Self {
            kept: Vec::new(),
            stride: 1,
            count: 0,
            sum: 0.0,
            max: f64::NEG_INFINITY,
        }
    }
}

impl Samples {
    pub fn push(&mut self, v: f64) {
        if !v.is_finite() {
            return;
        }
        if self.count.is_multiple_of(self.stride) {
            self.kept.push(v);
            if self.kept.len() >= SAMPLES_KEPT {
                let mut i = 0;
                self.kept.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride *= 2;
            }
        }
        self.count += 1;
        self.sum += v;
        self.max = self.max.max(v);
    }

    /// Samples kept for the percentiles (≤ [`SAMPLES_KEPT`]).
    pub fn kept(&self) -> usize {
        self.kept.len()
    }

    /// `(count, mean, p50, p99, max)` scaled by `scale`; `None` when empty.
    pub fn summary(&self, scale: f64) -> Option<(u64, f64, f64, f64, f64)> {
        if self.count == 0 {
            return None;
        }
        let mut v = self.kept.clone();
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| percentile_sorted(&v, q) * scale;
        let mean = self.sum / self.count as f64 * scale;
        Some((self.count, mean, rank(0.5), rank(0.99), self.max * scale))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact(v: &[f64]) -> (u64, f64, f64, f64, f64) {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let n = s.len();
        let mean = s.iter().sum::<f64>() / n as f64;
        let (p50, p99) = (percentile_sorted(&s, 0.5), percentile_sorted(&s, 0.99));
        (n as u64, mean, p50, p99, s[n - 1])
    }

    /// A permutation of 0..n (n prime to the multiplier), so no order helps the subsample.
    fn shuffled(n: u64) -> Vec<f64> {
        (0..n).map(|i| ((i * 7919) % n) as f64).collect()
    }

    #[test]
    fn up_to_the_cap_the_summary_is_exact() {
        let v = shuffled(SAMPLES_KEPT as u64 - 1);
        let mut s = Samples::default();
        v.iter().for_each(|x| s.push(*x));
        s.push(f64::NAN);
        assert_eq!(s.summary(1.0), Some(exact(&v)));
        assert_eq!(Samples::default().summary(1.0), None);
    }

    #[test]
    fn past_the_cap_memory_is_bounded_and_the_percentiles_close() {
        let n = 3 * SAMPLES_KEPT as u64 + 7;
        let v = shuffled(n);
        let mut s = Samples::default();
        v.iter().for_each(|x| s.push(*x));
        assert!(s.kept() <= SAMPLES_KEPT, "{} kept", s.kept());
        assert!(s.kept() >= SAMPLES_KEPT / 2, "{} kept", s.kept());
        let (count, mean, p50, p99, max) = s.summary(1.0).unwrap();
        let (n_x, mean_x, p50_x, p99_x, max_x) = exact(&v);
        assert_eq!((count, max), (n_x, max_x));
        assert!((mean - mean_x).abs() <= 1e-9 * mean_x, "{mean} vs {mean_x}");
        // A subsample of ≥ 4096 of a uniform spread: rank error < 1 % of the range.
        let tol = 0.01 * n as f64;
        assert!((p50 - p50_x).abs() <= tol, "p50 {p50} vs {p50_x}");
        assert!((p99 - p99_x).abs() <= tol, "p99 {p99} vs {p99_x}");
    }
}
