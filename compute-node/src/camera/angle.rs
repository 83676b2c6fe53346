//! Angle helpers: wrapping to (−π, π] and continuous unwrapping of a sampled angle.

use std::f64::consts::{PI, TAU};

/// Wrap an angle to (−π, π].
#[inline]
pub fn wrap_pi(a_rad: f64) -> f64 {
    let w = (a_rad + PI).rem_euclid(TAU) - PI;
    // rem_euclid maps onto [−π, π); move −π to +π so the interval is (−π, π].
    if w <= -PI { w + TAU } else { w }
}

/// The member of `wrapped_rad + 2πk` closest to `reference_rad`: unwrapping one sample
/// against the previous unwrapped one (valid while consecutive samples differ by less than π).
#[inline]
pub fn unwrap_near(reference_rad: f64, wrapped_rad: f64) -> f64 {
    reference_rad + wrap_pi(wrapped_rad - reference_rad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_interval_and_identity_mod_2pi() {
        for i in -2000..=2000 {
            let a = i as f64 * 0.0137;
            let w = wrap_pi(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            let k = (a - w) / TAU;
            assert!(
                (k - k.round()).abs() < 1e-9,
                "{a} -> {w} is not a 2π multiple away"
            );
        }
        assert_eq!(wrap_pi(-PI), PI);
        assert_eq!(wrap_pi(PI), PI);
    }

    #[test]
    fn unwrap_follows_a_ramp_across_pi() {
        let mut prev = 3.0;
        for k in 1..500 {
            let truth = 3.0 + 0.05 * k as f64;
            prev = unwrap_near(prev, wrap_pi(truth));
            assert!((prev - truth).abs() < 1e-9);
        }
    }
}
