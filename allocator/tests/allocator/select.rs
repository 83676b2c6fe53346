//! Eq. 7.2.1: costs against hand computation, the external rule, ties, errors, and
//! monotonicity in the predicted time.

use approx::assert_relative_eq;
use atoc_allocator::AllocatorError;
use atoc_allocator::select::{
    Candidate, Placed, SelectionWeights, price, price_as_placed, select, select_into,
};
use proptest::prelude::*;

fn cand(horizon: u16, u: [f64; 2], time_s: f64) -> Candidate {
    Candidate::onboard(horizon, u, time_s)
}

/// Reference ũ = (3, 1) from N = 100; default weights (C_u = 10 I, c_T = 50, c_ext = 200,
/// T_ext = τ = 0.02 s).
fn four() -> Vec<Candidate> {
    vec![
        cand(10, [1.0, 2.0], 0.004),
        cand(30, [2.5, 1.5], 0.010),
        cand(60, [3.0, 1.2], 0.019),
        cand(100, [3.0, 1.0], 0.030),
    ]
}

#[test]
fn defaults_are_table_8_4_with_times_in_units_of_t_ext() {
    let w = SelectionWeights::default();
    assert_eq!(w.c_u, [10.0, 10.0]);
    assert_eq!((w.c_t, w.c_ext), (50.0, 200.0));
    assert_eq!(w.t_ext_s, 0.02);
    assert_eq!(w.time_scale_s, w.t_ext_s);
    w.validate().unwrap();
}

#[test]
fn hand_computed_costs() {
    let s = select(&four(), &SelectionWeights::default(), true).unwrap();
    // N=10: 10·(−2)² + 10·1² + 50·0.2² = 52
    // N=30: 10·0.25 + 10·0.25 + 50·0.5² = 17.5
    // N=60: 10·0 + 10·0.04 + 50·0.95² = 45.525
    // N=100: 0 + 50·1.5² + 200 (external) = 312.5
    let expected = [52.0, 17.5, 45.525, 312.5];
    for (c, e) in s.costs.iter().zip(expected) {
        assert_relative_eq!(*c, e, max_relative = 1e-12);
    }
    assert_eq!(s.external, [false, false, false, true]);
    assert_eq!(s.index, 1);
    // Unavailable remote: N=100 is not eligible, but it was not chosen anyway.
    assert_eq!(
        select(&four(), &SelectionWeights::default(), false).unwrap(),
        s
    );
}

#[test]
fn reference_is_the_largest_horizon_in_any_order() {
    let w = SelectionWeights::default();
    let mut c = four();
    c.reverse();
    let s = select(&c, &w, true).unwrap();
    // N = 100 (now first) has a zero input term: only time and external cost remain.
    let t = c[0].time_s / w.time_scale_s;
    assert_relative_eq!(s.costs[0], w.c_t * t * t + w.c_ext, max_relative = 1e-12);
    assert_eq!(c[s.index].horizon, 30);
}

#[test]
fn time_scale_enters_squared() {
    let w = SelectionWeights {
        c_u: [0.0, 0.0],
        c_t: 1.0,
        c_ext: 0.0,
        t_ext_s: 1.0,
        time_scale_s: 0.01,
    };
    let s = select(&[cand(10, [0.0; 2], 0.03)], &w, true).unwrap();
    assert_relative_eq!(s.costs[0], 9.0, max_relative = 1e-12);
    assert_eq!(s.index, 0);
}

#[test]
fn external_rule() {
    let w = SelectionWeights {
        c_ext: 0.0,
        ..SelectionWeights::default()
    };
    // N=10: 10·9 + 50·0.1² = 90.5; N=100 (external): 50·1.05² = 55.125.
    let c = [cand(10, [0.0, 1.0], 0.002), cand(100, [3.0, 1.0], 0.021)];
    let on = select(&c, &w, true).unwrap();
    assert_relative_eq!(on.costs[0], 90.5, max_relative = 1e-12);
    assert_relative_eq!(on.costs[1], 55.125, max_relative = 1e-12);
    assert_eq!(on.external, [false, true]);
    assert_eq!(on.index, 1);
    // Without the compute node the cheaper external one is skipped; costs are unchanged.
    let off = select(&c, &w, false).unwrap();
    assert_eq!(off.index, 0);
    assert_eq!(off.costs, on.costs);
    assert_eq!(off.external, on.external);
    // Exactly at T_ext counts as external.
    let at = select(&[cand(10, [0.0; 2], w.t_ext_s)], &w, true).unwrap();
    assert_eq!(at.external, [true]);
}

#[test]
fn all_external_without_remote_still_chooses_the_cheapest() {
    let w = SelectionWeights::default();
    let c = [
        cand(10, [0.0, 1.0], 0.021),
        cand(30, [2.9, 1.0], 0.025),
        cand(100, [3.0, 1.0], 0.040),
    ];
    let s = select(&c, &w, false).unwrap();
    assert_eq!(s.external, [true, true, true]);
    // 90 + 55.125 + 200, 0.1 + 78.125 + 200, 200 + 200.
    assert_eq!(s.index, 1);
    assert_eq!(select(&c, &w, true).unwrap().index, 1);
}

#[test]
fn ties_go_to_the_smaller_horizon() {
    let w = SelectionWeights::default();
    let c = [
        cand(100, [1.0, 1.0], 0.01),
        cand(60, [1.0, 1.0], 0.01),
        cand(30, [1.0, 1.0], 0.01),
    ];
    let s = select(&c, &w, true).unwrap();
    assert_eq!(s.costs[0], s.costs[2]);
    assert_eq!(c[s.index].horizon, 30);
}

#[test]
fn zero_input_weight_picks_the_fastest() {
    let w = SelectionWeights {
        c_u: [0.0, 0.0],
        ..SelectionWeights::default()
    };
    let c = [
        cand(10, [9.0, -9.0], 0.012),
        cand(30, [0.0, 0.0], 0.003),
        cand(100, [3.0, 1.0], 0.015),
    ];
    assert_eq!(select(&c, &w, true).unwrap().index, 1);
}

#[test]
fn select_into_matches_select_and_checks_buffers() {
    let w = SelectionWeights::default();
    let c = four();
    let s = select(&c, &w, true).unwrap();
    let (mut costs, mut ext) = ([f64::NAN; 4], [true; 4]);
    let i = select_into(&c, &w, true, &mut costs, &mut ext).unwrap();
    assert_eq!(
        (i, costs.as_slice(), ext.as_slice()),
        (s.index, &s.costs[..], &s.external[..])
    );
    let mut short = [0.0; 3];
    assert!(matches!(
        select_into(&c, &w, true, &mut short, &mut ext),
        Err(AllocatorError::Invalid { .. })
    ));
}

#[test]
fn bad_input_is_an_error() {
    let w = SelectionWeights::default();
    assert!(matches!(
        select(&[], &w, true),
        Err(AllocatorError::Empty(_))
    ));
    let bad = [
        cand(10, [f64::NAN, 0.0], 0.01),
        cand(10, [0.0, 0.0], f64::INFINITY),
        cand(10, [0.0, 0.0], -1e-3),
        cand(10, [1e200, 0.0], 0.01),
    ];
    for b in bad {
        let c = [b, cand(100, [0.0; 2], 0.01)];
        assert!(
            matches!(select(&c, &w, true), Err(AllocatorError::Invalid { .. })),
            "{b:?}"
        );
    }
    let dup = [cand(30, [0.0; 2], 0.01), cand(30, [1.0; 2], 0.01)];
    assert!(select(&dup, &w, true).is_err());
    for bad_w in [
        SelectionWeights {
            c_u: [-1.0, 1.0],
            ..w.clone()
        },
        SelectionWeights {
            c_t: f64::NAN,
            ..w.clone()
        },
        SelectionWeights {
            c_ext: -1.0,
            ..w.clone()
        },
        SelectionWeights {
            t_ext_s: 0.0,
            ..w.clone()
        },
        SelectionWeights {
            time_scale_s: f64::INFINITY,
            ..w.clone()
        },
    ] {
        assert!(bad_w.validate().is_err());
        assert!(select(&four(), &bad_w, true).is_err());
    }
}

#[test]
fn weights_serde_is_strict_and_defaulted() {
    let w: SelectionWeights = serde_json::from_str(r#"{"c_t": 5.0}"#).unwrap();
    assert_eq!(w.c_t, 5.0);
    assert_eq!(w.c_ext, 200.0);
    assert!(serde_json::from_str::<SelectionWeights>(r#"{"c_x": 5.0}"#).is_err());
}

fn candidates() -> impl Strategy<Value = Vec<Candidate>> {
    prop::collection::btree_set(1u16..200, 1..6).prop_flat_map(|hs| {
        let n = hs.len();
        prop::collection::vec((-10.0..10.0f64, -10.0..10.0f64, 0.0..0.05f64), n).prop_map(
            move |v| {
                hs.iter()
                    .zip(v)
                    .map(|(&h, (a, b, t))| cand(h, [a, b], t))
                    .collect()
            },
        )
    })
}

proptest! {
    #[test]
    fn raising_a_time_never_makes_it_newly_chosen(
        c in candidates(),
        pick in 0usize..6,
        delta in 0.0..0.05f64,
        remote in any::<bool>(),
    ) {
        let w = SelectionWeights::default();
        let j = pick % c.len();
        let before = select(&c, &w, remote).unwrap();
        let mut slower = c.clone();
        slower[j].time_s += delta;
        let after = select(&slower, &w, remote).unwrap();
        prop_assert!(after.costs[j] >= before.costs[j]);
        prop_assert!(!(after.index == j && before.index != j));
    }

    #[test]
    fn without_input_weight_the_fastest_is_chosen(c in candidates()) {
        let w = SelectionWeights { c_u: [0.0, 0.0], ..SelectionWeights::default() };
        let s = select(&c, &w, true).unwrap();
        let fastest = c.iter().map(|c| c.time_s).fold(f64::INFINITY, f64::min);
        prop_assert_eq!(c[s.index].time_s, fastest);
    }

    #[test]
    fn the_chosen_cost_is_minimal_among_eligible(c in candidates(), remote in any::<bool>()) {
        let w = SelectionWeights::default();
        let s = select(&c, &w, remote).unwrap();
        let all_ext = s.external.iter().all(|&e| e);
        let eligible = |i: usize| remote || all_ext || !s.external[i];
        prop_assert!(eligible(s.index));
        for i in (0..c.len()).filter(|&i| eligible(i)) {
            prop_assert!(s.costs[s.index] <= s.costs[i]);
        }
        let nmax = (0..c.len()).max_by_key(|&i| c[i].horizon).unwrap();
        let t = c[nmax].time_s / w.time_scale_s;
        let ext = if s.external[nmax] { w.c_ext } else { 0.0 };
        prop_assert_eq!(s.costs[nmax], w.c_t * t * t + ext);
    }
}

/// A candidate priced at both places: onboard `time_s`, remote `remote_s`.
fn both(horizon: u16, u: [f64; 2], time_s: f64, remote_s: f64) -> Candidate {
    Candidate {
        remote_time_s: Some(remote_s),
        ..cand(horizon, u, time_s)
    }
}

/// Hand-computed (module docs): C_u = 10 I, c_T = 50, c_ext = 5, T_ext = 0.02 s, τ = 0.03 s.
fn slow_weights() -> SelectionWeights {
    SelectionWeights {
        c_ext: 5.0,
        time_scale_s: 0.03,
        ..SelectionWeights::default()
    }
}

#[test]
fn remote_times_price_each_candidate_at_its_cheaper_place() {
    let w = slow_weights();
    // N = 10 fits onboard; N = 30 is cheaper onboard; N = 100 does not fit onboard (25 ms).
    let c = [
        both(10, [1.0, 0.0], 0.003, 0.0008),
        both(30, [2.5, 0.5], 0.008, 0.0012),
        both(100, [3.0, 1.0], 0.025, 0.0019),
    ];
    let s = select(&c, &w, true).unwrap();
    let t = |x: f64| 50.0 * (x / 0.03) * (x / 0.03);
    // N = 10: onboard 10·(4 + 1) + t(3 ms) = 50.5; remote 50 + t(0.8 ms) + 5: onboard.
    assert_relative_eq!(s.costs[0], 50.0 + t(0.003), max_relative = 1e-12);
    // N = 30: onboard 10·(0.25 + 0.25) + t(8 ms) = 8.56; remote 5 + 5 + t(1.2 ms) = 10.08.
    assert_relative_eq!(s.costs[1], 5.0 + t(0.008), max_relative = 1e-12);
    // N = 100: only remote fits: 0 + t(1.9 ms) + 5.
    assert_relative_eq!(s.costs[2], t(0.0019) + 5.0, max_relative = 1e-12);
    assert_eq!(s.external, vec![false, false, true]);
    assert_eq!(s.index, 2, "N = 100 on the node is the cheapest");

    // The link slows: every remote time over T_ext. N = 100 fits nowhere (priced onboard +
    // c_ext, not eligible); the choice is onboard.
    let slow: Vec<Candidate> = c
        .iter()
        .map(|k| Candidate {
            remote_time_s: Some(k.remote_time_s.unwrap() + 0.03),
            ..*k
        })
        .collect();
    let s = select(&slow, &w, true).unwrap();
    assert_eq!(s.external, vec![false, false, false]);
    assert_eq!(s.index, 1);
    assert_relative_eq!(s.costs[2], t(0.025) + 5.0, max_relative = 1e-12);

    // No live node: same as the slow link.
    assert_eq!(select(&c, &w, false).unwrap().index, 1);
}

#[test]
fn a_choice_is_priced_where_it_was_placed_even_over_the_budget() {
    let w = slow_weights();
    let t = |x: f64| 50.0 * (x / 0.03) * (x / 0.03);
    // Remote 21 ms (just over T_ext), onboard 1.2 s: fits nowhere.
    let over = both(100, [3.0, 1.0], 1.2, 0.021);
    let p = price(&over, &w, true);
    assert!(p.fits_nowhere);
    assert_relative_eq!(p.rest, t(1.2) + 5.0, max_relative = 1e-12);
    // Sent to the node, it is what the node's 21 ms cost, not the 1.2 s onboard solve.
    assert_relative_eq!(
        price_as_placed(&over, &w, Placed::Node),
        t(0.021) + 5.0,
        max_relative = 1e-12
    );
    // Run onboard, it is the onboard solve with J_ext.
    assert_relative_eq!(
        price_as_placed(&over, &w, Placed::Onboard),
        t(1.2) + 5.0,
        max_relative = 1e-12
    );
    // A candidate cheaper on the node but run onboard pays the onboard time.
    let both_fit = both(30, [2.5, 0.5], 0.012, 0.002);
    assert!(price(&both_fit, &w, true).external);
    assert_relative_eq!(
        price_as_placed(&both_fit, &w, Placed::Onboard),
        t(0.012),
        max_relative = 1e-12
    );
    // A fallback: the 15 ms the request lost, then the 12 ms onboard solve, and c_ext.
    let after = Placed::AfterRemote { lost_s: 0.015 };
    assert_relative_eq!(
        price_as_placed(&both_fit, &w, after),
        t(0.027) + 5.0,
        max_relative = 1e-12
    );
    // It costs more than either place alone: the wait is spent and the request paid for.
    assert!(price_as_placed(&both_fit, &w, after) > price_as_placed(&both_fit, &w, Placed::Node));
    assert!(
        price_as_placed(&both_fit, &w, after) > price_as_placed(&both_fit, &w, Placed::Onboard)
    );
}

proptest! {
    /// Where a candidate fits at the place `price` picks, pricing it as placed there agrees.
    #[test]
    fn pricing_as_placed_agrees_with_price_where_it_fits(
        t in 0.0f64..0.04,
        r in proptest::option::of(0.0f64..0.04),
        remote in any::<bool>(),
    ) {
        let w = slow_weights();
        let c = Candidate { remote_time_s: r, ..cand(60, [1.0, -1.0], t) };
        let p = price(&c, &w, remote);
        if !p.fits_nowhere {
            let placed = if p.external { Placed::Node } else { Placed::Onboard };
            prop_assert!((price_as_placed(&c, &w, placed) - p.rest).abs() <= 1e-12 * (1.0 + p.rest));
        }
    }
}

#[test]
fn when_nothing_fits_the_cheapest_runs_onboard() {
    let w = slow_weights();
    let c = [
        both(30, [2.0, 1.0], 0.021, 0.05),
        both(100, [3.0, 1.0], 0.040, 0.06),
    ];
    let s = select(&c, &w, true).unwrap();
    assert_eq!(s.external, vec![false, false], "fits nowhere: onboard");
    let t = |x: f64| 50.0 * (x / 0.03) * (x / 0.03);
    assert_relative_eq!(s.costs[0], 10.0 + t(0.021) + 5.0, max_relative = 1e-12);
    assert_eq!(s.index, 0);
}

proptest! {
    /// Pricing a remote option never makes the choice costlier than the onboard-only one.
    #[test]
    fn a_remote_option_never_raises_the_chosen_cost(
        u in proptest::collection::vec((-5.0f64..5.0, -5.0f64..5.0), 3),
        t in proptest::collection::vec(0.0f64..0.04, 3),
        r in proptest::collection::vec(0.0f64..0.04, 3),
    ) {
        let w = slow_weights();
        let hs = [10u16, 30, 100];
        let on: Vec<Candidate> = (0..3).map(|i| cand(hs[i], [u[i].0, u[i].1], t[i])).collect();
        let with: Vec<Candidate> = (0..3)
            .map(|i| both(hs[i], [u[i].0, u[i].1], t[i], r[i]))
            .collect();
        let a = select(&on, &w, false).unwrap();
        let b = select(&with, &w, true).unwrap();
        // Some candidate fits onboard: the onboard-only choice is a real one.
        if on.iter().any(|k| !w.is_external(k.time_s)) {
            prop_assert!(b.costs[b.index] <= a.costs[a.index] + 1e-9);
        }
    }
}

#[test]
fn an_expected_input_term_replaces_the_difference_and_is_checked() {
    let w = SelectionWeights::default();
    let mut c = four();
    // N = 30 carries E[(u − ũ)²] = (4, 1): 10·4 + 10·1 + 50·0.5² = 62.5, whatever its u.
    c[1].input_sq_radps2 = Some([4.0, 1.0]);
    let s = select(&c, &w, true).unwrap();
    assert_relative_eq!(s.costs[1], 62.5, max_relative = 1e-12);
    assert_relative_eq!(s.costs[0], 52.0, max_relative = 1e-12);
    assert_eq!(s.index, 2, "N = 60 (45.525) is now the cheapest");
    for bad in [[-1.0, 0.0], [f64::NAN, 0.0], [0.0, f64::INFINITY]] {
        c[1].input_sq_radps2 = Some(bad);
        assert!(
            matches!(select(&c, &w, true), Err(AllocatorError::Invalid { .. })),
            "{bad:?}"
        );
    }
}
