//! Scenario files: the shipped ones parse and pass; bad ones are rejected with a clear error.

use atoc_world_sim::scenario::{SegmentSpec, build_trajectory};
use atoc_world_sim::*;

fn read_dir_scenarios() -> Vec<(String, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().and_then(|x| x.to_str()) == Some("toml") {
            let name = p.file_stem().unwrap().to_str().unwrap().to_string();
            out.push((name, std::fs::read_to_string(&p).unwrap()));
        }
    }
    out.sort();
    out
}

#[test]
fn every_shipped_scenario_parses_passes_and_is_built_in() {
    let files = read_dir_scenarios();
    assert!(files.len() >= 4);
    let lim = ActuationLimits::thesis();
    for (name, text) in &files {
        let s = Scenario::from_toml_str(text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.name(), name, "file name and `name` agree");
        assert_eq!(
            scenario::builtin::toml(name),
            Some(text.as_str()),
            "{name} is embedded verbatim"
        );
        let a = s.actuation();
        assert!(
            a.max_wheel_fraction <= 1.0 - lim.margin + 1e-12,
            "{name}: {a:?}"
        );
        assert!(a.max_speed_mps > 0.05, "{name} moves");
        // Starts at rest, ends at rest at the descent altitude.
        let tr = s.trajectory();
        let end = tr.sample(s.duration_s() + 1.0);
        assert!(end.vel.norm() < 1e-12 && end.acc.norm() < 1e-12);
        assert!((end.pos[2] - s.spec().descent.altitude_m).abs() < 1e-12);
        assert!(tr.sample(0.0).vel.norm() < 1e-12);
    }
    assert_eq!(files.len(), scenario::builtin::names().len());
    let thesis = Scenario::builtin("thesis").unwrap();
    assert!(
        (50.0..=65.0).contains(&thesis.duration_s()),
        "{}",
        thesis.duration_s()
    );
    assert!(
        thesis
            .spec()
            .segments
            .iter()
            .filter(|s| matches!(s, SegmentSpec::Arc { .. }))
            .count()
            >= 2
    );
}

#[test]
fn unknown_builtin_lists_the_known_ones() {
    let e = Scenario::builtin("nope").unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("nope") && msg.contains("thesis") && msg.contains("figure_eight"),
        "{msg}"
    );
}

/// A constant-speed arc of radius ρ needs `v/r (1 + d/(2ρ))` rad/s at its faster wheel.
/// `blend_s = 0` keeps the junctions sharp, so the arc's own value is the peak (a blend into
/// a tight arc overshoots the curvature by about 1 %).
fn arc_scenario(v: f64, rho: f64) -> String {
    format!(
        r#"
name = "arc_test"
blend_s = 0.0
[takeoff]
altitude_m = 1.0
duration_s = 3.0
[[segment]]
kind = "line"
duration_s = 6.0
speed_start_mps = 0.0
speed_end_mps = {v}
[[segment]]
kind = "arc"
name = "too fast"
duration_s = 20.0
radius_m = {rho}
turn = "right"
speed_end_mps = {v}
[[segment]]
kind = "line"
duration_s = 6.0
speed_end_mps = 0.0
[descent]
altitude_m = 0.3
duration_s = 3.0
"#
    )
}

#[test]
fn over_fast_arc_is_rejected_at_the_closed_form_threshold() {
    let lim = ActuationLimits::thesis();
    for rho in [0.3, 0.6, 1.5] {
        let factor = 1.0 + lim.axle_length_m / (2.0 * rho);
        let v_crit = (1.0 - lim.margin) * lim.wheel_speed_max_radps * lim.wheel_radius_m / factor;
        let ok = Scenario::from_toml_str(&arc_scenario(0.99 * v_crit, rho)).unwrap();
        let needed = 0.99 * v_crit / lim.wheel_radius_m * factor;
        assert!(
            (ok.actuation().max_wheel_speed_radps - needed).abs() < 1e-3 * needed,
            "{:?}",
            ok.actuation()
        );
        let err = Scenario::from_toml_str(&arc_scenario(1.01 * v_crit, rho)).unwrap_err();
        let msg = err.to_string();
        match err {
            ScenarioError::Actuation {
                segment,
                value,
                limit,
                t_s,
                ..
            } => {
                assert_eq!(segment, "segment 2 (arc \"too fast\")");
                assert!((limit - 9.0).abs() < 1e-12);
                assert!(value > limit && value < 1.011 * limit, "{value}");
                assert!((9.0..29.0).contains(&t_s), "inside the arc: {t_s}");
            }
            other => panic!("wrong error {other:?}"),
        }
        assert!(
            msg.contains("segment 2") && msg.contains("too fast") && msg.contains("m/s"),
            "{msg}"
        );
    }
}

#[test]
fn over_fast_line_names_the_speed() {
    let text = arc_scenario(0.2, 1.0).replace(
        "speed_end_mps = 0.0\n[descent]",
        "speed_end_mps = 0.4\n[descent]",
    );
    let msg = Scenario::from_toml_str(&text).unwrap_err().to_string();
    assert!(msg.starts_with("segment 3 (line) exceeds"), "{msg}");
    assert!(
        msg.contains("ground speed 0.30") && msg.contains("limit 0.3060 m/s"),
        "{msg}"
    );
    // The same scenario passes for a faster agent.
    let fast = ActuationLimits {
        wheel_speed_max_radps: 20.0,
        ..ActuationLimits::thesis()
    };
    assert!(Scenario::from_toml_str_with(&text, &fast).is_ok());
}

#[test]
fn unknown_fields_and_kinds_are_rejected() {
    let good = arc_scenario(0.1, 1.0);
    assert!(Scenario::from_toml_str(&good).is_ok());
    let cases = [
        good.replace(
            "name = \"arc_test\"",
            "name = \"arc_test\"\ncolour = \"red\"",
        ),
        good.replace("radius_m = 1", "radious_m = 1"),
        good.replace("kind = \"arc\"", "kind = \"spiral\""),
        good.replace("[takeoff]\n", "[takeoff]\nspeed = 1\n"),
        good.replace(
            "name = \"arc_test\"",
            "name = \"arc_test\"\n[yaw]\nkind = \"constant\"\nyaw_rad = 0\nrate = 1",
        ),
        good.replace("name = \"arc_test\"", "name = \"arc_test\"\n[start]\nx = 1"),
    ];
    for text in cases {
        match Scenario::from_toml_str(&text) {
            Err(ScenarioError::Parse(msg)) => assert!(msg.contains("unknown"), "{msg}"),
            other => panic!("accepted or wrong error: {other:?}\n{text}"),
        }
    }
    assert!(matches!(
        Scenario::from_toml_str("name = 3"),
        Err(ScenarioError::Parse(_))
    ));
}

#[test]
fn bad_values_are_typed_errors_naming_the_part() {
    let good = arc_scenario(0.1, 1.0);
    let cases = [
        (good.replace("radius_m = 1", "radius_m = 0"), "segment 2"),
        (
            good.replace("duration_s = 20.0", "duration_s = -1.0"),
            "segment 2",
        ),
        (
            good.replace("duration_s = 20.0", "duration_s = nan"),
            "segment 2",
        ),
        (
            good.replace("speed_start_mps = 0.0", "speed_start_mps = -0.1"),
            "segment 1",
        ),
        (
            good.replace(
                "duration_s = 3.0\n[[segment]]",
                "duration_s = 0.0\n[[segment]]",
            ),
            "takeoff",
        ),
        (
            good.replace("altitude_m = 1.0", "altitude_m = inf"),
            "takeoff",
        ),
    ];
    for (text, what) in cases {
        let e = Scenario::from_toml_str(&text).unwrap_err();
        assert!(matches!(e, ScenarioError::Invalid { .. }), "{e:?}");
        assert!(e.to_string().contains(what), "{e} should name {what}");
    }
}

#[test]
fn random_waypoints_are_seeded_and_inside_their_square() {
    let text = |seed: u64| {
        format!(
            "name = \"w\"\nseed = {seed}\n[takeoff]\naltitude_m = 1\nduration_s = 2\n[start]\nx_m = 3\ny_m = -1\n\
             [[segment]]\nkind = \"random_waypoints\"\ncount = 8\nhalf_extent_m = 1.0\nspeed_max_mps = 0.2\n\
             [descent]\naltitude_m = 0.3\nduration_s = 2\n"
        )
    };
    let a = Scenario::from_toml_str(&text(1)).unwrap();
    let b = Scenario::from_toml_str(&text(1)).unwrap();
    let c = Scenario::from_toml_str(&text(2)).unwrap();
    assert_eq!(a, b);
    let end = |s: &Scenario| s.trajectory().sample(s.duration_s()).pos;
    assert!(
        (end(&a) - end(&c)).norm() > 1e-3,
        "different seeds give different paths"
    );
    let mut t = 0.0;
    while t < a.duration_s() {
        let p = a.trajectory().sample(t).pos;
        assert!((p[0] - 3.0).abs() <= 1.0 + 1e-12 && (p[1] + 1.0).abs() <= 1.0 + 1e-12);
        t += 0.1;
    }
    // Peak leg speed never exceeds speed_max.
    assert!(a.actuation().max_speed_mps <= 0.2 + 1e-9);
    // The waypoints come from ChaCha8 seeded with the scenario seed, 53-bit uniforms
    // (portable across platforms and rand versions): recompute the first one.
    use rand::{RngCore, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let expected = nalgebra::Vector2::new(3.0 + (2.0 * u() - 1.0), -1.0 + (2.0 * u() - 1.0));
    let first = match &a.trajectory().pieces()[1].piece {
        trajectory::Piece::Legs { legs } => legs[0].to,
        p => panic!("{p:?}"),
    };
    assert!(
        (first - expected).norm() < 1e-15,
        "{first:?} vs {expected:?}"
    );
}

#[test]
fn figure_eight_closes_and_chains() {
    let s = Scenario::builtin("figure_eight").unwrap();
    let spec = s.spec();
    let tr = build_trajectory(spec).unwrap();
    // The eight starts and ends at the same point, at the same velocity.
    let eight = &tr.pieces()[2];
    assert!(eight.label.contains("figure_eight"));
    let (a, b) = (eight.piece.eval(0.0), eight.piece.eval(eight.duration_s));
    assert!((a.p - b.p).norm() < 1e-9 && (a.v - b.v).norm() < 1e-9);
    // Entered along the line's heading (x axis) at the line's end speed.
    assert!(
        a.v[1].abs() < 1e-12 && (a.v[0] - 0.245).abs() < 1e-3,
        "{:?}",
        a.v
    );
    assert_eq!(tr.label_at(1.0), "takeoff");
    assert_eq!(tr.label_at(s.duration_s() - 0.5), "descent");
}

#[test]
fn labels_follow_the_timeline() {
    let s = Scenario::builtin("thesis").unwrap();
    let tr = s.trajectory();
    let mut t = s.spec().takeoff.duration_s;
    for (i, seg) in s.spec().segments.iter().enumerate() {
        let d = match seg {
            SegmentSpec::Hover { duration_s, .. }
            | SegmentSpec::Line { duration_s, .. }
            | SegmentSpec::Arc { duration_s, .. } => *duration_s,
            _ => unreachable!(),
        };
        assert!(
            tr.label_at(t + 0.5 * d)
                .starts_with(&format!("segment {} (", i + 1))
        );
        t += d;
    }
    assert!((t + s.spec().descent.duration_s - s.duration_s()).abs() < 1e-12);
}
