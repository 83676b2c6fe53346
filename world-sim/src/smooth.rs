//! The septic smoothstep used for every blend and ramp of the reference trajectory.
//!
//! `S(u) = 35u⁴ − 84u⁵ + 70u⁶ − 20u⁷` on `[0, 1]`, 0 before and 1 after. Its first three
//! derivatives vanish at both ends, so anything built from it is C³: the position controller
//! differentiates the reference up to the jerk (A.2.11 and the attitude rate feed-forward), so
//! the reference must have a continuous jerk.
//!
//! `S'(u) = 140 u³(1−u)³`, `S''(u) = 420 u²(1−u)²(1−2u)`, `S'''(u) = 840 u(1−u)(1−5u+5u²)`,
//! `∫₀ᵘ S = 7u⁵ − 14u⁶ + 10u⁷ − 5u⁸/2` (= 1/2 at u = 1, continued linearly after).

/// `[S, S', S'', S''']` at `u` (derivatives with respect to `u`), clamped outside `[0, 1]`.
#[inline]
pub fn septic(u: f64) -> [f64; 4] {
    if u <= 0.0 {
        return [0.0, 0.0, 0.0, 0.0];
    }
    if u >= 1.0 {
        return [1.0, 0.0, 0.0, 0.0];
    }
    let w = 1.0 - u;
    let u2 = u * u;
    let s = u2 * u2 * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u)));
    let s1 = 140.0 * u2 * u * w * w * w;
    let s2 = 420.0 * u2 * w * w * (1.0 - 2.0 * u);
    let s3 = 840.0 * u * w * (1.0 - 5.0 * u + 5.0 * u2);
    [s, s1, s2, s3]
}

/// `∫₀ᵘ S(r) dr`: 0 before 0, `1/2 + (u − 1)` after 1.
#[inline]
pub fn septic_integral(u: f64) -> f64 {
    if u <= 0.0 {
        return 0.0;
    }
    if u >= 1.0 {
        return 0.5 + (u - 1.0);
    }
    let u5 = u * u * u * u * u;
    u5 * (7.0 + u * (-14.0 + u * (10.0 - 2.5 * u)))
}

/// Peak of `S'` (at u = 1/2): a rest-to-rest move of length L in time T peaks at
/// `SEPTIC_PEAK_SLOPE · L / T`.
pub const SEPTIC_PEAK_SLOPE: f64 = 35.0 / 16.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-5;
        for k in 1..100 {
            let u = k as f64 / 100.0;
            let [_, s1, s2, s3] = septic(u);
            let fd = |i: usize| (septic(u + h)[i] - septic(u - h)[i]) / (2.0 * h);
            assert!((fd(0) - s1).abs() < 1e-6, "S' at {u}");
            assert!((fd(1) - s2).abs() < 1e-5, "S'' at {u}");
            assert!((fd(2) - s3).abs() < 1e-4, "S''' at {u}");
            let fi = (septic_integral(u + h) - septic_integral(u - h)) / (2.0 * h);
            assert!((fi - septic(u)[0]).abs() < 1e-8, "∫S at {u}");
        }
    }

    #[test]
    fn ends_are_flat_and_continuous() {
        for u in [0.0, 1.0] {
            let inside = septic(if u == 0.0 { 1e-9 } else { 1.0 - 1e-9 });
            let outside = septic(if u == 0.0 { -1e-9 } else { 1.0 + 1e-9 });
            for i in 0..4 {
                assert!(
                    (inside[i] - outside[i]).abs() < 1e-6,
                    "component {i} at {u}"
                );
            }
        }
        assert!((septic_integral(1.0) - 0.5).abs() < 1e-15);
        assert!((septic_integral(1.0 - 1e-12) - 0.5).abs() < 1e-9);
        assert!((septic(0.5)[1] - SEPTIC_PEAK_SLOPE).abs() < 1e-12);
    }
}
