//! Ground robots in the world: held commands, effective times, encoders, determinism.

use atoc_control::{DdrModel, DdrParams, DdrState, WheelInput, ddr::idx, wheel};
use atoc_world_sim::*;

const MS: u64 = 1_000_000;

fn world(cfg: WorldConfig) -> World {
    World::new(cfg, Scenario::builtin("hover_line").unwrap()).unwrap()
}

fn two_robots() -> WorldConfig {
    WorldConfig {
        robots: vec![
            RobotConfig::default(),
            RobotConfig {
                id: "ugv1".into(),
                initial: InitialState {
                    x_m: 1.0,
                    theta_rad: 0.5,
                    ..Default::default()
                },
                ..Default::default()
            },
        ],
        ..Default::default()
    }
}

#[test]
fn a_held_command_reaches_and_keeps_the_commanded_wheel_speeds() {
    let mut w = world(WorldConfig::default());
    let cmd = [8.0, -5.0];
    w.apply_command_at(0, 0, cmd).unwrap();
    w.advance_to(20_000 * MS).unwrap();
    let p = DdrParams::thesis();
    let check = |w: &World| {
        let s = w.ugv(0).unwrap();
        let ss_r = wheel::steady_state(&p.right, cmd[0]);
        let ss_l = wheel::steady_state(&p.left, cmd[1]);
        for k in 0..3 {
            assert!(
                (s.state[idx::I_R + k] - ss_r[k]).abs() < 1e-6 * (1.0 + ss_r[k].abs()),
                "right {k}: {:?}",
                s.state
            );
            assert!(
                (s.state[idx::I_L + k] - ss_l[k]).abs() < 1e-6 * (1.0 + ss_l[k].abs()),
                "left {k}: {:?}",
                s.state
            );
        }
        assert_eq!(s.command_radps, cmd);
    };
    check(&w);
    // No new command for 10 s more: still held.
    w.advance_to(30_000 * MS).unwrap();
    check(&w);
}

#[test]
fn commands_take_effect_at_their_time_not_before() {
    let mut w = world(WorldConfig::default());
    let t_eff = 500 * MS + 300_000; // off the 1 ms grid
    let cmd = [6.0, 3.0];
    w.apply_command_at(0, t_eff, cmd).unwrap();
    w.advance_to(500 * MS).unwrap();
    // Before: nothing moved at all (zero state under zero command is exact).
    assert_eq!(w.ugv_state(0).unwrap(), DdrState::zeros());
    assert_eq!(w.ugv(0).unwrap().command_radps, [0.0, 0.0]);
    assert_eq!(w.robot(0).unwrap().pending_commands(), 1);
    w.advance_to(501 * MS).unwrap();
    assert_eq!(w.ugv(0).unwrap().command_radps, cmd);
    // Same as the model integrated by hand with the switch at t_eff.
    let m = DdrModel::thesis();
    let u = WheelInput::new(cmd[0], cmd[1]);
    let mut x = DdrState::zeros();
    x = m.step(&x, &u, 0.7e-3).unwrap();
    let mut t = 501 * MS;
    w.advance_to(1_000 * MS).unwrap();
    while t < 1_000 * MS {
        x = m.step(&x, &u, 1e-3).unwrap();
        t += MS;
    }
    let got = w.ugv_state(0).unwrap();
    assert!((got - x).norm() < 1e-12, "{got:?} vs {x:?}");
    assert!(got[idx::OMEGA_R] > 0.1);
}

#[test]
fn queue_orders_by_effective_time_and_late_commands_apply_at_once() {
    let mut w = world(WorldConfig::default());
    // Pushed out of order.
    w.apply_command_at(0, 30 * MS, [3.0, 3.0]).unwrap();
    w.apply_command_at(0, 10 * MS, [1.0, 1.0]).unwrap();
    w.apply_command_at(0, 20 * MS, [2.0, 2.0]).unwrap();
    w.apply_command_at(0, 20 * MS, [2.5, 2.5]).unwrap(); // same time: the later call wins
    for (t, expect) in [(15, 1.0), (25, 2.5), (35, 3.0)] {
        w.advance_to(t * MS).unwrap();
        assert_eq!(
            w.ugv(0).unwrap().command_radps,
            [expect, expect],
            "at {t} ms"
        );
    }
    // A late command (effective time already past) applies from the next step.
    w.apply_command_at(0, 5 * MS, [4.0, 4.0]).unwrap();
    assert_eq!(w.ugv(0).unwrap().command_radps, [3.0, 3.0]);
    w.advance_to(36 * MS).unwrap();
    assert_eq!(w.ugv(0).unwrap().command_radps, [4.0, 4.0]);
    assert_eq!(w.robot(0).unwrap().pending_commands(), 0);
}

/// One wheel with its angle under a constant command, exactly: with `z = [i, ω, e, φ, 1]`,
/// `ż = A z` (A.1.4 plus `φ̇ = ω`, the constant input carried by the last state), so
/// `z(t) = e^{At} z(0)`.
fn wheel_angle_exact(p: &atoc_control::WheelParams, omega_d: f64, t_s: f64) -> f64 {
    let f = wheel::state_matrix(p);
    let g = wheel::input_matrix(p) * omega_d;
    // z = [i, ω, e, φ, 1]: ż = A z.
    let mut a = nalgebra::SMatrix::<f64, 5, 5>::zeros();
    a.fixed_view_mut::<3, 3>(0, 0).copy_from(&f);
    a.fixed_view_mut::<3, 1>(0, 4).copy_from(&g);
    a[(3, 1)] = 1.0;
    let z0 = nalgebra::SVector::<f64, 5>::from([0.0, 0.0, 0.0, 0.0, 1.0]);
    ((a * t_s).exp() * z0)[3]
}

#[test]
fn wheel_angles_and_encoders_match_the_exact_solution() {
    let mut w = world(WorldConfig::default());
    let cmd = [7.0, -4.0];
    w.apply_command_at(0, 0, cmd).unwrap();
    let first = w.take_encoder_readings();
    assert_eq!(first.len(), 1);
    assert_eq!(first[0].t_ns, 0);
    assert_eq!(first[0].counts, [0, 0]);
    let p = DdrParams::thesis();
    let cpr = w.config().encoder.counts_per_rev;
    let period = w.encoder_period_ns();
    assert_eq!(period, 10 * MS);
    let mut n_readings = 0;
    for k in 1..=300u64 {
        w.advance_to(k * period).unwrap();
        let truth = w.ugv(0).unwrap();
        let t_s = (k * period) as f64 * 1e-9;
        let exact = [
            wheel_angle_exact(&p.right, cmd[0], t_s),
            wheel_angle_exact(&p.left, cmd[1], t_s),
        ];
        for (j, (got, want)) in truth.wheel_angles_rad.iter().zip(exact).enumerate() {
            assert!(
                (got - want).abs() < 1e-9 * (1.0 + want.abs()),
                "wheel {j} at {t_s}"
            );
        }
        let r = w.take_encoder_readings();
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].t_ns, k * period);
        for j in 0..2 {
            let c = truth.wheel_angles_rad[j] * f64::from(cpr) / std::f64::consts::TAU;
            let diff = c - r[0].counts[j] as f64;
            assert!(
                (0.0..1.0).contains(&diff),
                "counts {} vs {c}",
                r[0].counts[j]
            );
            assert!(
                (r[0].angle_rad[j] - truth.wheel_angles_rad[j]).abs()
                    <= std::f64::consts::TAU / f64::from(cpr)
            );
        }
        n_readings += 1;
    }
    assert_eq!(n_readings, 300);
    // Steady state: about 7 rad/s × 3 s of turning on the right wheel.
    let a = w.ugv(0).unwrap().wheel_angles_rad[0];
    assert!(a > 15.0 && a < 21.0, "{a}");
}

#[test]
fn readings_accumulate_between_drains_for_every_robot() {
    let mut w = world(two_robots());
    w.advance_to(95 * MS).unwrap();
    let r = w.take_encoder_readings();
    // t = 0, 10, ..., 90 ms for two robots, in time order then robot order.
    assert_eq!(r.len(), 20);
    for (k, pair) in r.chunks(2).enumerate() {
        assert_eq!((pair[0].robot, pair[1].robot), (0, 1));
        assert_eq!(pair[0].t_ns, k as u64 * 10 * MS);
        assert_eq!(pair[1].t_ns, pair[0].t_ns);
    }
    assert_eq!(w.time_ns(), 95 * MS);
    assert!(w.take_encoder_readings().is_empty());
    assert_eq!(w.robot_ids(), vec!["ugv0", "ugv1"]);
    assert_eq!(w.robot_index("ugv1"), Some(1));
    assert_eq!(w.ugv(1).unwrap().state[0], 1.0);
}

fn run_stream(cfg: WorldConfig) -> (Vec<EncoderReading>, Vec<u64>) {
    let mut w = world(cfg);
    let mut bits = Vec::new();
    let mut readings = Vec::new();
    for k in 0..150u64 {
        if k % 10 == 0 {
            w.apply_command_at(
                0,
                k * 20 * MS + 7 * MS,
                [(k as f64 * 0.37).sin() * 8.0, 4.0],
            )
            .unwrap();
            w.apply_command_at(1, k * 20 * MS + 3 * MS, [2.0, -3.0])
                .unwrap();
        }
        w.advance_to((k + 1) * 20 * MS).unwrap();
        let u = w.uav();
        bits.extend(u.position_m.iter().chain(&u.euler_rad).map(|v| v.to_bits()));
        for g in w.ugvs() {
            bits.extend(
                g.state
                    .iter()
                    .chain(&g.wheel_angles_rad)
                    .map(|v| v.to_bits()),
            );
        }
        readings.extend(w.take_encoder_readings());
    }
    (readings, bits)
}

#[test]
fn same_seed_same_stream_different_seed_different_noise() {
    let mut cfg = two_robots();
    cfg.encoder.noise_std_counts = 3.0;
    cfg.seed = 11;
    let (ra, ba) = run_stream(cfg.clone());
    let (rb, bb) = run_stream(cfg.clone());
    assert_eq!(ra, rb);
    assert_eq!(ba, bb);
    cfg.seed = 12;
    let (rc, bc) = run_stream(cfg);
    assert_eq!(ba, bc, "the seed only drives the encoder noise");
    assert_ne!(ra, rc);
    // Noise of σ = 3 counts: readings stray from the noiseless ones by a few counts.
    let mut quiet = two_robots();
    quiet.encoder.noise_std_counts = 0.0;
    let (rq, _) = run_stream(quiet);
    let d: Vec<f64> = ra
        .iter()
        .zip(&rq)
        .map(|(a, q)| (a.counts[0] - q.counts[0]) as f64)
        .collect();
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
    assert!((2.0..4.5).contains(&rms), "rms {rms} counts");
}

#[test]
fn the_result_does_not_depend_on_how_time_is_sliced() {
    let cmds = |w: &mut World| {
        w.apply_command_at(0, 123_456_789, [5.0, 2.0]).unwrap();
        w.apply_command_at(0, 777_000_001, [-1.0, 6.0]).unwrap();
    };
    let mut a = world(WorldConfig::default());
    cmds(&mut a);
    a.advance_to(2_000 * MS).unwrap();
    let mut b = world(WorldConfig::default());
    cmds(&mut b);
    let mut t = 0u64;
    let mut k = 0u64;
    while t < 2_000 * MS {
        t = (t + 1_000_000 + (k * 7_919_311) % 13_000_000).min(2_000 * MS);
        b.advance_to(t).unwrap();
        k += 1;
    }
    assert!(k > 100);
    assert_eq!(a.ugv(0), b.ugv(0));
    assert_eq!(a.uav(), b.uav());
    assert_eq!(a.take_encoder_readings(), b.take_encoder_readings());
}

#[test]
fn truth_parameters_can_differ_from_nominal() {
    let cfg = WorldConfig {
        robots: vec![RobotConfig {
            scale: ParamScale {
                wheel_radius: 1.1,
                resistance: 1.2,
                ..Default::default()
            },
            ..Default::default()
        }],
        ..Default::default()
    };
    let mut w = world(cfg);
    let p = w.robot(0).unwrap().model().params;
    assert!((p.wheel_radius_m - 0.034 * 1.1).abs() < 1e-15);
    assert!(
        (p.right.resistance_ohm - 2.4).abs() < 1e-12
            && (p.left.resistance_ohm - 2.16).abs() < 1e-12
    );
    w.apply_command_at(0, 0, [5.0, 5.0]).unwrap();
    w.advance_to(15_000 * MS).unwrap();
    // Equal wheel speeds at steady state: a straight line at r_true · ω (the heading was set
    // by the transient, in which the two different wheels diverge).
    let s0 = w.ugv(0).unwrap().state;
    w.advance_to(16_000 * MS).unwrap();
    let s1 = w.ugv(0).unwrap().state;
    let dist = (s1[idx::X] - s0[idx::X]).hypot(s1[idx::Y] - s0[idx::Y]);
    assert!((dist - 0.034 * 1.1 * 5.0).abs() < 1e-6, "speed {dist}");
    assert!((s1[idx::THETA] - s0[idx::THETA]).abs() < 1e-6);
}

#[test]
fn bad_requests_are_typed_errors() {
    let mut w = world(WorldConfig::default());
    assert_eq!(
        w.apply_command_at(3, 0, [1.0, 1.0]),
        Err(WorldError::UnknownRobot(3))
    );
    assert!(matches!(
        w.apply_command_at(0, 0, [f64::NAN, 1.0]),
        Err(WorldError::NonFiniteCommand(_))
    ));
    w.advance_to(10 * MS).unwrap();
    assert!(matches!(
        w.advance_to(5 * MS),
        Err(WorldError::TimeBackwards { .. })
    ));
    for k in 0..robot::COMMAND_QUEUE_CAPACITY {
        w.apply_command_at(0, 1_000_000 * MS + k as u64, [1.0, 1.0])
            .unwrap();
    }
    assert!(matches!(
        w.apply_command_at(0, 0, [1.0, 1.0]),
        Err(WorldError::QueueFull { .. })
    ));
    // Within a step nothing happens, and that is not an error.
    w.advance_to(10 * MS + 999_999).unwrap();
    assert_eq!(w.time_ns(), 10 * MS);
}

#[test]
fn wheel_angle_matches_trapezoid_of_the_wheel_speed() {
    // Independent of the closed form: integrate the recorded ω by the trapezoid rule at 1 ms.
    let mut w = world(WorldConfig::default());
    w.apply_command_at(0, 0, [9.0, 2.0]).unwrap();
    let mut prev = w.ugv(0).unwrap();
    let mut phi = [0.0; 2];
    for k in 1..=2000u64 {
        w.advance_to(k * MS).unwrap();
        let s = w.ugv(0).unwrap();
        phi[0] += 0.5e-3 * (prev.state[idx::OMEGA_R] + s.state[idx::OMEGA_R]);
        phi[1] += 0.5e-3 * (prev.state[idx::OMEGA_L] + s.state[idx::OMEGA_L]);
        prev = s;
    }
    // Trapezoid error ~ h² T max|ω̈| / 12 ≈ 1e-6 · 2 · 1e3 / 12.
    for (got, want) in prev.wheel_angles_rad.iter().zip(phi) {
        assert!((got - want).abs() < 2e-4, "{got} vs {want}");
    }
}
