//! The world as a whole: config parsing and validation, the UAV flying its scenario.

use atoc_world_sim::*;

const MS: u64 = 1_000_000;

#[test]
fn the_uav_flies_the_thesis_scenario_on_its_reference() {
    let sc = Scenario::builtin("thesis").unwrap();
    let mut w = World::new(WorldConfig::default(), sc).unwrap();
    let u0 = w.uav();
    let p = QuadParams::thesis();
    assert_eq!(u0.position_m, [0.0, 0.0, 0.0]);
    assert!((u0.thrust_n - p.mass_kg * p.gravity_mps2).abs() < 1e-9);
    let mut worst = 0.0f64;
    for k in 1..=200u64 {
        w.advance_to(k * 100 * MS).unwrap();
        let u = w.uav();
        let r = w.reference();
        let t_s = (k * 100 * MS) as f64 * 1e-9;
        assert_eq!(r, w.scenario().trajectory().sample(t_s));
        let d = (nalgebra::Vector3::from(u.position_m) - r.pos).norm();
        worst = worst.max(d);
        let [x, y, th, v] = u.ground_projection();
        assert_eq!([x, y], [u.position_m[0], u.position_m[1]]);
        assert!((v - u.velocity_mps[0].hypot(u.velocity_mps[1])).abs() < 1e-15);
        if v > 0.05 {
            let rv = r.vel.xy();
            assert!(atoc_control::angle::wrap_pi(th - rv[1].atan2(rv[0])).abs() < 1e-3);
        }
        for wr in u.rotor_speeds_radps {
            assert!((0.0..=p.rotor_speed_max_radps).contains(&wr));
        }
    }
    // Exact feed-forward of a smooth reference: micrometre tracking.
    assert!(worst < 1e-4, "tracking error {worst} m");
    assert!(w.uav().position_m[2] > 0.9, "airborne");
}

#[test]
fn a_finer_world_step_gives_the_same_flight() {
    let sc = Scenario::builtin("arc_spiral").unwrap();
    let mut a = World::new(WorldConfig::default(), sc.clone()).unwrap();
    let fine = WorldConfig {
        fine_step_ns: 250_000,
        ..Default::default()
    };
    let mut b = World::new(fine, sc).unwrap();
    for w in [&mut a, &mut b] {
        w.apply_command_at(0, 0, [4.0, 3.0]).unwrap();
        w.advance_to(12_000 * MS).unwrap();
    }
    let (ua, ub) = (a.uav(), b.uav());
    for k in 0..3 {
        assert!((ua.position_m[k] - ub.position_m[k]).abs() < 1e-9);
    }
    let (ga, gb) = (a.ugv(0).unwrap(), b.ugv(0).unwrap());
    for k in 0..9 {
        assert!(
            (ga.state[k] - gb.state[k]).abs() < 1e-9 * (1.0 + ga.state[k].abs()),
            "{k}"
        );
    }
}

const EXAMPLE: &str = r#"
world_id = "lab"
seed = 5
fine_step_ns = 500000
scenario = "figure_eight"

[encoder]
rate_hz = 200
counts_per_rev = 1024
noise_std_counts = 0.5

[quadrotor.params]
mass_kg = 1.6
inertia_kg_m2 = [0.03, 0.03, 0.06]
arm_length_m = 0.25
thrust_coeff = 6e-6
drag_torque_ratio_m = 0.05
rotor_speed_max_radps = 1300.0

[quadrotor.gains]
kpp = [40.0, 40.0, 40.0]
kip = [0.0, 0.0, 0.1]
kdp = [12.0, 12.0, 10.0]
kpa = [150.0, 150.0, 50.0]
kda = [15.0, 15.0, 10.0]

[[robot]]
id = "ugv0"
[robot.initial]
x_m = 0.5
theta_rad = 1.0
[robot.scale]
wheel_radius = 1.02

[[robot]]
id = "ugv1"
[robot.params]
wheel_radius_m = 0.035
axle_length_m = 0.17
[robot.params.right]
resistance_ohm = 2.0
inductance_h = 0.03
motor_constant = 0.5
friction = 1e-7
inertia_kg_m2 = 0.01
kp = 0.1
ki = 2.0
[robot.params.left]
resistance_ohm = 1.8
inductance_h = 0.02
motor_constant = 0.6
friction = 2e-7
inertia_kg_m2 = 0.008
kp = 0.2
ki = 1.0
"#;

#[test]
fn config_parses_from_toml_and_builds_a_world() {
    let cfg = WorldConfig::from_toml_str(EXAMPLE).unwrap();
    assert_eq!(cfg.world_id, "lab");
    assert_eq!(cfg.encoder_period_ns(), 5 * MS);
    assert_eq!(cfg.robots.len(), 2);
    assert_eq!(cfg.robots[0].initial.theta_rad, 1.0);
    assert!((cfg.robots[0].truth_params().wheel_radius_m - 0.034 * 1.02).abs() < 1e-15);
    assert_eq!(cfg.robots[1].truth_params().axle_length_m, 0.17);
    assert_eq!(cfg.quadrotor.params.gravity_mps2, 9.81);
    assert_eq!(cfg.quadrotor.gains.max_tilt_rad, 0.5);
    let mut w = World::new(cfg, Scenario::builtin("figure_eight").unwrap()).unwrap();
    w.advance_to(50 * MS).unwrap();
    assert_eq!(w.take_encoder_readings().len(), 2 * 11);
    assert_eq!(w.ugv(0).unwrap().state[2], 1.0);

    // Defaults: Table 3.2 / 3.3 / 3.4 / 8.5, one robot.
    let d = WorldConfig::from_toml_str("").unwrap();
    assert_eq!(d, WorldConfig::default());
    assert_eq!(d.fine_step_ns, MS);
    assert_eq!(d.encoder.counts_per_rev, 4096);
    assert_eq!(
        d.robots[0].truth_params(),
        atoc_control::DdrParams::thesis()
    );
    assert_eq!(
        d.robots[0].initial.to_state(),
        atoc_control::DdrState::zeros()
    );
}

#[test]
fn config_errors_are_typed() {
    let parse_err = |t: &str| {
        matches!(
            WorldConfig::from_toml_str(t),
            Err(WorldError::ConfigParse(_))
        )
    };
    assert!(parse_err("colour = 1"));
    assert!(parse_err("[encoder]\nrate = 5"));
    assert!(parse_err(
        "[[robot]]\nid = \"a\"\n[robot.scale]\nradius = 2"
    ));
    assert!(parse_err("[quadrotor.params]\nmass = 2"));
    let sc = Scenario::builtin("hover_line").unwrap();
    let invalid = |cfg: WorldConfig| {
        matches!(
            World::new(cfg, sc.clone()),
            Err(WorldError::InvalidConfig(_))
        )
    };
    let d = WorldConfig::default;
    assert!(invalid(WorldConfig {
        fine_step_ns: 0,
        ..d()
    }));
    assert!(
        invalid(WorldConfig {
            fine_step_ns: 3 * MS,
            ..d()
        }),
        "10 ms is not a multiple of 3 ms"
    );
    let mut c = d();
    c.encoder.rate_hz = 7;
    assert!(invalid(c));
    let mut c = d();
    c.encoder.noise_std_counts = -1.0;
    assert!(invalid(c));
    let mut c = d();
    c.robots.push(RobotConfig::default());
    assert!(invalid(c), "duplicate id");
    let mut c = d();
    c.robots[0].scale.inductance = 0.0;
    assert!(invalid(c));
    let mut c = d();
    c.robots[0].initial.x_m = f64::NAN;
    assert!(invalid(c));
    let mut c = d();
    c.quadrotor.params.rotor_speed_max_radps = 500.0;
    assert!(invalid(c), "cannot hover");
}
