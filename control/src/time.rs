//! Seconds and nanoseconds: the wire carries integer nanoseconds, the math seconds.

/// Rounds seconds to nanoseconds; negative, NaN or infinite inputs give 0.
#[inline]
pub fn s_to_ns(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s * 1e9).round() as u64
    } else {
        0
    }
}

/// Nanoseconds to seconds.
#[inline]
pub fn ns_to_s(ns: u64) -> f64 {
    ns as f64 * 1e-9
}
