//! The figures' data against what the synthetic run was built to show.

use atoc_plot::ChaseTrace;
use atoc_plot::series::*;
use atoc_world_sim::ScoreConfig;

use crate::common::{HEADING_OFFSET_RAD, OFFSET_M, synthetic};

fn trace() -> ChaseTrace {
    ChaseTrace::from_messages(synthetic(3.0))
}

#[test]
fn position_error_is_the_distance_at_matched_stamps() {
    let mut t = trace();
    // A robot sample with no target sample at its stamp is not an error sample.
    let extra = t.robots["r1"].truth[5];
    let r = t.robots.get_mut("r1").unwrap();
    r.truth.push(atoc_plot::trace::UgvSample {
        stamp_ns: extra.stamp_ns + 1,
        ..extra
    });
    let e = position_error(&t.uav, &t.robots["r1"]);
    assert_eq!(e.len(), t.uav.len());
    for ((ts, err), u) in e.iter().zip(&t.uav) {
        assert!((ts - u.stamp_ns as f64 * 1e-9).abs() < 1e-12);
        assert!((err - OFFSET_M).abs() < 1e-9, "{ts}: {err}");
    }
}

#[test]
fn heading_error_is_modulo_pi_and_only_while_the_target_moves() {
    let t = trace();
    let h = heading_error(&t.uav, &t.robots["r1"], 0.1);
    // Still for the first second: 200 of the 301 samples have a heading.
    assert_eq!(h.len(), 201);
    assert!(h.iter().all(|&(ts, _)| ts >= 1.0));
    // Reversed and turned by the offset: −offset modulo π, not π + offset.
    for &(ts, e) in &h {
        assert!((e + HEADING_OFFSET_RAD).abs() < 1e-9, "{ts}: {e}");
    }
    // Faster than the target: nothing scored.
    assert!(heading_error(&t.uav, &t.robots["r1"], 0.6).is_empty());
}

#[test]
fn the_score_counts_after_the_transient_only() {
    let t = trace();
    let cfg = ScoreConfig {
        transient_s: 2.0,
        heading_min_speed_mps: 0.1,
    };
    let s = score(&t.uav, &t.robots["r1"], &cfg);
    // 2.00 … 3.00 s at 100 Hz.
    assert_eq!(s.samples, 101);
    assert_eq!(s.heading_samples, 101);
    assert!((s.position_error_rms_m - OFFSET_M).abs() < 1e-9);
    assert!((s.heading_error_rms_rad - HEADING_OFFSET_RAD).abs() < 1e-9);
}

#[test]
fn out_of_bound_commands_are_flagged_and_only_those() {
    let t = trace();
    let c = &t.robots["r1"].commands;
    let b = WheelBounds::default();
    let right = out_of_bounds(c, Wheel::Right, &b);
    // The one command of 12.5 rad/s at 1.0 s, applied 5 ms later.
    assert_eq!(right.len(), 1);
    assert!((right[0].0 - 1.005).abs() < 1e-12 && right[0].1 == 12.5);
    assert!(out_of_bounds(c, Wheel::Left, &b).is_empty());
    // Tighter bounds flag every left command (−3 rad/s).
    let tight = WheelBounds {
        min_radps: -2.0,
        max_radps: 20.0,
    };
    assert_eq!(out_of_bounds(c, Wheel::Left, &tight).len(), c.len());
    assert!(out_of_bounds(c, Wheel::Right, &tight).is_empty());
    // Applied times: stamp + delay.
    let applied = commands_applied(c, Wheel::Left);
    assert!(applied.iter().zip(c).all(|(a, c)| {
        (a.0 - (c.stamp_ns + 5_000_000) as f64 * 1e-9).abs() < 1e-12 && a.1 == -3.0
    }));
}

#[test]
fn the_horizon_and_placement_series_match_the_decisions() {
    let t = trace();
    let d = &t.robots["r1"].decisions;
    let h = horizons(d);
    assert_eq!(h.len(), d.len());
    for ((ts, n), x) in h.iter().zip(d) {
        assert_eq!(*n, x.horizon);
        assert_eq!(*n, Some(if *ts >= 1.0 { 60 } else { 30 }));
    }
    assert_eq!(lanes(d), ["onboard", "n1"]);
    // Solves by where they ran: the fallback at step 30 ran onboard, the held step 31 none.
    let onboard = solve_times_ms(d, "onboard");
    let remote = solve_times_ms(d, "n1");
    assert_eq!(onboard.len(), 26);
    assert_eq!(remote.len() + onboard.len(), d.len() - 1);
    assert!(onboard.iter().any(|p| (p.0 - 1.2).abs() < 1e-9));
    assert!(remote.iter().all(|p| (p.1 - 12.0).abs() < 1e-9));
}

#[test]
fn segments_split_at_gaps() {
    let s = [(0.0, 1.0), (0.1, 1.0), (0.5, 2.0), (0.6, 2.0), (2.0, 3.0)];
    let parts = segments(&s, 0.2);
    assert_eq!(parts.iter().map(|p| p.len()).collect::<Vec<_>>(), [2, 2, 1]);
    assert!(segments(&[], 0.2).is_empty());
}
