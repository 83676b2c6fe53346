//! Every built-in scenario runs in lockstep with modeled compute times (deterministic: the
//! same seed gives the same run) and is scored: tracking after the transient and the landing
//! at the end of the descent. The figures of docs/scenarios.md come from the release build;
//! here only what must hold on any machine is asserted.

use atoc::run::{ChaseArgs, RunArgs, RunSummary, resolve_config};
use atoc_protocol::WireFormat;
use atoc_world_sim::Scenario;

fn chase(scenario: &str, duration_s: Option<f64>) -> RunSummary {
    let cfg = resolve_config(&RunArgs {
        chase: ChaseArgs {
            scenario: Some(scenario.into()),
            duration_s,
            modeled_timing: true,
            ..ChaseArgs::default()
        },
        ..RunArgs::default()
    })
    .expect("config");
    crate::run::chase(cfg, WireFormat::Postcard)
}

#[test]
fn every_builtin_scenario_runs_and_is_scored_with_its_landing() {
    let _one_at_a_time = crate::common::procs::serial();
    let names = atoc_world_sim::scenario::builtin::names();
    assert!(names.len() >= 8, "{names:?}");
    for name in ["waypoint_dwells", "sharp_corners", "spinning_yaw"] {
        assert!(names.contains(&name), "{name} is built in");
    }
    let ts_s = 0.04;
    for name in names {
        let scenario = Scenario::builtin(name).unwrap();
        let touchdown_s = scenario.touchdown_s();
        let s = chase(name, None);
        let periods = (scenario.duration_s() / ts_s).ceil() as u64;
        assert_eq!(s.steps, periods + 1, "{name}: the whole scenario");
        assert_eq!(s.missed_deadlines, 0, "{name}: modeled N = 30 fits in T_s");
        assert_eq!(s.rejected_messages, 0, "{name}");
        let score = &s.scores["ugv0"];
        assert!(score.samples > 1000, "{name}: {score:?}");
        assert!(score.position_error_rms_m.is_finite(), "{name}: {score:?}");
        assert!(score.heading_samples > 0, "{name}: the target moves");
        // The robot keeps up everywhere (the figures are ~1-3 cm; this bound has a wide
        // margin, so it holds whatever changes in the last digits of the solver).
        assert!(
            score.position_error_rms_m < 0.06,
            "{name}: position RMS {} m",
            score.position_error_rms_m
        );
        // The heading follows the target's direction of motion (the figures are 0.06-0.11
        // rad with the shipped target estimate; the earlier, slower one gave up to 0.33 on
        // the scenarios with dwells and corners).
        assert!(
            score.heading_error_rms_rad < 0.2,
            "{name}: heading RMS {} rad",
            score.heading_error_rms_rad
        );

        // The landing: scored once, at the first truth sample at or after touchdown.
        let landing = s
            .landing
            .get("ugv0")
            .unwrap_or_else(|| panic!("{name}: landed"));
        assert!(
            landing.t_s >= touchdown_s - 1e-9 && landing.t_s < touchdown_s + ts_s,
            "{name}: touchdown {touchdown_s} s, scored at {} s",
            landing.t_s
        );
        let deck_m = scenario.spec().descent.altitude_m;
        assert!(
            (landing.uav_altitude_m - deck_m).abs() < 0.05,
            "{name}: the quadrotor is down at {deck_m} m: {landing:?}"
        );
        // At rest over the robot: the reference holds still after a rest-to-rest descent.
        assert!(landing.offset_m < 0.1, "{name}: {landing:?}");
        assert!(landing.relative_speed_mps < 0.1, "{name}: {landing:?}");
        assert!(landing.horizontal_relative_speed_mps <= landing.relative_speed_mps + 1e-15);
        assert_eq!(s.landing_offset_max_m, landing.offset_m, "one robot");
        let text = s.table();
        assert!(text.contains("landing ugv0"), "{text}");
        let json = serde_json::to_value(&s).unwrap();
        assert!(json["landing"]["ugv0"]["offset_m"].is_number(), "{json}");
        assert!(json["world"]["landing"]["ugv0"]["relative_speed_mps"].is_number());
    }
}

#[test]
fn a_run_that_ends_before_the_descent_has_no_landing() {
    let _one_at_a_time = crate::common::procs::serial();
    let s = chase("hover_line", Some(6.0));
    assert!(s.landing.is_empty(), "{:?}", s.landing);
    assert!(s.landing_offset_max_m.is_nan());
    let json = serde_json::to_value(&s).unwrap();
    assert!(json["landing_offset_max_m"].is_null(), "no landing: null");
    assert!(s.table().contains("landing             not reached"));
}
