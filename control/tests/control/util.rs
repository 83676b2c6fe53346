//! The shared helpers: angle wrap, time units, checks, percentiles.

use std::f64::consts::{PI, TAU};

use atoc_control::angle::{unwrap_near, wrap_pi};
use atoc_control::check::{all_finite, finite, non_negative, positive};
use atoc_control::stats::{percentile, percentile_sorted};
use atoc_control::time::{ns_to_s, s_to_ns};
use proptest::prelude::*;

proptest! {
    #[test]
    fn wrap_is_in_range_and_a_multiple_of_two_pi_away(a in -1e4f64..1e4) {
        let w = wrap_pi(a);
        prop_assert!(w > -PI && w <= PI, "{} -> {}", a, w);
        let k = (a - w) / TAU;
        prop_assert!((k - k.round()).abs() < 1e-9 * (1.0 + a.abs()));
    }

    #[test]
    /// Up to 10^14 ns (28 h): beyond, f64 seconds no longer resolve a nanosecond.
    fn s_to_ns_round_trips_to_a_nanosecond(ns in 0u64..100_000_000_000_000) {
        prop_assert_eq!(s_to_ns(ns_to_s(ns)), ns);
    }

    #[test]
    fn percentile_is_an_element_with_enough_below(v in proptest::collection::vec(-1e6f64..1e6, 1..60), q in 0.01f64..1.0) {
        let p = percentile(&v, q);
        prop_assert!(v.contains(&p));
        let at_or_below = v.iter().filter(|&&x| x <= p).count();
        let below = v.iter().filter(|&&x| x < p).count();
        // Nearest rank: ceil(q·n) samples at or below, fewer strictly below.
        let rank = (q * v.len() as f64).ceil() as usize;
        prop_assert!(at_or_below >= rank && below < rank.max(1));
    }
}

#[test]
fn wrap_keeps_plus_pi_and_maps_minus_pi_to_it() {
    assert_eq!(wrap_pi(-PI), PI);
    assert_eq!(wrap_pi(PI), PI);
    assert_eq!(wrap_pi(0.0), 0.0);
    assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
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

#[test]
fn s_to_ns_rounds_and_clamps() {
    assert_eq!(s_to_ns(0.04), 40_000_000);
    assert_eq!(s_to_ns(1.4e-9), 1);
    assert_eq!(s_to_ns(-1.0), 0);
    assert_eq!(s_to_ns(f64::NAN), 0);
    assert_eq!(s_to_ns(f64::INFINITY), 0);
}

#[test]
fn checks_accept_their_range_and_name_the_field() {
    assert_eq!(positive("a", 2.0), Ok(2.0));
    assert_eq!(non_negative("a", 0.0), Ok(0.0));
    assert_eq!(finite("a", -3.0), Ok(-3.0));
    assert!(all_finite("a", &[1.0, 2.0]).is_ok());
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = positive("ts_s", bad).unwrap_err();
        assert_eq!(e.field, "ts_s");
        assert!(e.to_string().starts_with("ts_s must be positive"), "{e}");
    }
    assert!(non_negative("a", -1e-300).is_err());
    assert!(finite("a", f64::NEG_INFINITY).is_err());
    let e = all_finite("v", &[1.0, f64::NAN, 3.0]).unwrap_err();
    assert!(e.value.is_nan());
}

#[test]
fn percentile_nearest_rank_on_known_data() {
    let v = [5.0, 1.0, 4.0, 2.0, 3.0];
    assert_eq!(percentile(&v, 0.5), 3.0);
    assert_eq!(percentile(&v, 0.2), 1.0);
    assert_eq!(percentile(&v, 0.21), 2.0);
    assert_eq!(percentile(&v, 1.0), 5.0);
    assert!(percentile(&[], 0.5).is_nan());
    assert_eq!(percentile_sorted(&[1.0, 2.0], 0.5), 1.0);
}
