//! Angles: wrapping to (−π, π] and continuous unwrapping of a sampled angle.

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
