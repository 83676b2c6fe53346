//! The quadrotor under its controller: hover, step responses against the linearized loop,
//! independence of the ground path from yaw, integration accuracy, rotor saturation.

use atoc_world_sim::scenario::YawSpec;
use atoc_world_sim::*;
use nalgebra::{SMatrix, SVector, Vector3};

fn fly(q: &Quadrotor, traj: &Trajectory, dt: f64, t_end: f64) -> Vec<(f64, QuadState)> {
    let r0 = traj.sample(0.0);
    let mut x = QuadState::at_rest(r0.pos, r0.yaw_rad);
    let n = (t_end / dt).round() as usize;
    let mut out = Vec::with_capacity(n + 1);
    out.push((0.0, x));
    for k in 0..n {
        x = q.step(&x, k as f64 * dt, dt, &|t| traj.sample(t));
        out.push(((k + 1) as f64 * dt, x));
    }
    out
}

#[test]
fn hover_commands_weight_and_stays_put() {
    let q = Quadrotor::thesis();
    let p = *q.params();
    let pos = Vector3::new(1.0, -2.0, 1.5);
    let yaw = 0.4;
    let r = RefSample::hover(pos, yaw);
    let mut x = QuadState::at_rest(pos, yaw);
    let u = q.control(&x, &r);
    let weight = p.mass_kg * p.gravity_mps2;
    assert!((u.thrust_cmd_n - weight).abs() < 1e-12 * weight);
    assert!((u.thrust_n - weight).abs() < 1e-9 * weight);
    assert!(u.torque_nm.norm() < 1e-9);
    assert!(!u.saturated);
    for w in u.rotor_speeds_radps.iter() {
        assert!((w - p.hover_rotor_speed_radps()).abs() < 1e-6);
    }
    let dt = 1e-3;
    for k in 0..5000 {
        x = q.step(&x, k as f64 * dt, dt, &|_| r);
        assert!((x.position() - pos).norm() < 1e-9, "drift at step {k}");
        assert!((x.euler() - Vector3::new(0.0, 0.0, yaw)).norm() < 1e-9);
        assert!(x.velocity().norm() < 1e-9 && x.body_rates().norm() < 1e-9);
    }
}

/// The x channel linearized about hover (ψ_d = 0): `ë = −g ϑ`,
/// `J_y ϑ̈ = K_da(ϑ̇* − ϑ̇) + K_pa(ϑ* − ϑ)`, `ϑ* = (K_pp e + K_dp ė + K_ip ∫e)/g`,
/// `ϑ̇* = (K_pp ė − K_dp g ϑ + K_ip e)/g`; state `[∫e, e, ė, ϑ, ϑ̇]`.
fn linear_x_channel(q: &Quadrotor) -> SMatrix<f64, 5, 5> {
    let g = q.params().gravity_mps2;
    let j = q.params().inertia_kg_m2[1];
    let k = q.gains();
    let (kp, ki, kd) = (k.kpp[0], k.kip[0], k.kdp[0]);
    let (kpa, kda) = (k.kpa[1], k.kda[1]);
    // ϑ* and ϑ̇* as rows over the state.
    let th_d = [ki / g, kp / g, kd / g, 0.0, 0.0];
    let th_rate_d = [0.0, ki / g, kp / g, -kd, 0.0];
    let mut a = SMatrix::<f64, 5, 5>::zeros();
    a[(0, 1)] = 1.0;
    a[(1, 2)] = 1.0;
    a[(2, 3)] = -g;
    a[(3, 4)] = 1.0;
    for c in 0..5 {
        a[(4, c)] = (kda * th_rate_d[c] + kpa * th_d[c]) / j;
    }
    a[(4, 3)] -= kpa / j;
    a[(4, 4)] -= kda / j;
    a
}

#[test]
fn x_step_follows_the_linearized_loop_and_settles() {
    let q = Quadrotor::thesis();
    // 1 mm: ϑ*(0) = 5e-3 rad; K_pa ϑ*(0) = 0.76 N·m stays within the rotors' authority
    // (a 5 mm step already saturates them for a few milliseconds).
    let step = 0.001;
    let r = RefSample::hover(Vector3::new(step, 0.0, 1.0), 0.0);
    let mut x = QuadState::at_rest(Vector3::new(0.0, 0.0, 1.0), 0.0);
    let a = linear_x_channel(&q);
    let z0 = SVector::<f64, 5>::from([0.0, step, 0.0, 0.0, 0.0]);
    let dt = 1e-3;
    let mut last_outside = 0.0;
    for k in 1..=4000 {
        let t = k as f64 * dt;
        x = q.step(&x, t - dt, dt, &|_| r);
        let e = step - x.position()[0];
        let e_lin = ((a * t).exp() * z0)[1];
        // Neglected terms are O(ϑ²) ≈ 2.5e-5 relative.
        assert!(
            (e - e_lin).abs() < 1e-4 * step,
            "t = {t}: e = {e}, linear {e_lin}"
        );
        if e.abs() > 0.02 * step {
            last_outside = t;
        }
        assert!(!q.control(&x, &r).saturated, "saturated at {t}");
        let off_axis = Vector3::new(x.position()[1], x.position()[2] - 1.0, x.euler()[0]);
        assert!(
            off_axis.norm() < 1e-9,
            "t = {t}: y, z − 1, roll = {off_axis:?}"
        );
    }
    // The linear loop leaves the 2 % band for good at ≈ 1.05 s (attitude pole −10.2 rad/s in
    // cascade with the position poles); 1.5 s leaves room for the nonlinearity.
    assert!(
        last_outside > 0.5 && last_outside < 1.5,
        "2 % settling at {last_outside} s"
    );
}

#[test]
fn z_step_is_exactly_the_linear_pid_loop() {
    // With level attitude A.2.13a cancels gravity exactly: z̈ = z̈*, a linear PID loop
    // `[∫e, e, ė]' = [e, ė, −(K_ip ∫e + K_pp e + K_dp ė)]`.
    let q = Quadrotor::thesis();
    let k = q.gains();
    let step = 0.1;
    let r = RefSample::hover(Vector3::new(0.0, 0.0, 1.0 + step), 0.0);
    let mut x = QuadState::at_rest(Vector3::new(0.0, 0.0, 1.0), 0.0);
    let a = SMatrix::<f64, 3, 3>::new(
        0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -k.kip[2], -k.kpp[2], -k.kdp[2],
    );
    let z0 = nalgebra::Vector3::new(0.0, step, 0.0);
    let dt = 1e-3;
    let mut last_outside = 0.0;
    for n in 1..=3000 {
        let t = n as f64 * dt;
        x = q.step(&x, t - dt, dt, &|_| r);
        assert!(!q.control(&x, &r).saturated);
        let e = 1.0 + step - x.position()[2];
        let e_lin = ((a * t).exp() * z0)[1];
        assert!((e - e_lin).abs() < 1e-9, "t = {t}: {e} vs {e_lin}");
        if e.abs() > 0.02 * step {
            last_outside = t;
        }
    }
    // Poles ≈ −5 ± 5j (and −0.01, cancelled): 2 % settling ≈ 0.8 s.
    assert!(last_outside < 1.2, "2 % settling at {last_outside} s");
}

fn with_yaw(name: &str, yaw: YawSpec) -> Scenario {
    let mut spec = Scenario::builtin(name).unwrap().spec().clone();
    spec.yaw = yaw;
    Scenario::from_spec(spec, &ActuationLimits::thesis()).unwrap()
}

#[test]
fn ground_path_does_not_depend_on_yaw() {
    let q = Quadrotor::thesis();
    let flat = with_yaw("figure_eight", YawSpec::Constant { yaw_rad: 0.0 });
    let swing = with_yaw(
        "figure_eight",
        YawSpec::Sine {
            amplitude_rad: 0.8,
            period_s: 20.0,
            offset_rad: 0.3,
        },
    );
    let t_end = 30.0;
    let a = fly(&q, flat.trajectory(), 1e-3, t_end);
    let b = fly(&q, swing.trajectory(), 1e-3, t_end);
    let (mut dxy, mut dyaw, mut travel) = (0.0f64, 0.0f64, 0.0f64);
    for ((_, xa), (_, xb)) in a.iter().zip(&b) {
        dxy = dxy.max((xa.position().xy() - xb.position().xy()).norm());
        dyaw = dyaw.max(atoc_control::angle::wrap_pi(xa.euler()[2] - xb.euler()[2]).abs());
        travel = travel.max(xa.position().xy().norm());
    }
    assert!(dyaw > 0.5, "the yaw references must differ (max Δψ {dyaw})");
    assert!(travel > 1.0, "the path must go somewhere ({travel} m)");
    // Only the small-angle inversion (A.2.10) sees ψ: its O(ϑ²) errors, with ϑ ~ 1e-2 here,
    // are corrected by the feedback, leaving sub-micrometre differences.
    assert!(dxy < 1e-5, "x, y paths differ by {dxy} m");
}

#[test]
fn fine_step_agrees_with_a_ten_times_finer_run() {
    let q = Quadrotor::thesis();
    let sc = Scenario::builtin("thesis").unwrap();
    let t_end = 16.0; // takeoff, hover, the first line and into the first arc
    let coarse = fly(&q, sc.trajectory(), 1e-3, t_end);
    let fine = fly(&q, sc.trajectory(), 1e-4, t_end);
    let mut d = 0.0f64;
    for (i, (t, xc)) in coarse.iter().enumerate() {
        let (tf, xf) = &fine[10 * i];
        assert!((t - tf).abs() < 1e-9);
        d = d.max((xc.position() - xf.position()).norm());
        d = d.max((xc.euler() - xf.euler()).norm());
    }
    assert!(d < 1e-9, "1 kHz and 10 kHz differ by {d}");
    // And it flew: the final position is on the reference.
    let (t, x) = coarse.last().unwrap();
    assert!((x.position() - sc.trajectory().sample(*t).pos).norm() < 1e-4);
    assert!(x.position()[0] > 0.3);
}

#[test]
fn a_large_step_saturates_the_rotors_within_their_limits() {
    let q = Quadrotor::thesis();
    let p = *q.params();
    let r = RefSample::hover(Vector3::new(2.0, -1.0, 4.0), 1.0);
    let mut x = QuadState::at_rest(Vector3::new(0.0, 0.0, 1.0), 0.0);
    let dt = 1e-3;
    let mut saw_saturation = false;
    let mut max_tilt = 0.0f64;
    for k in 0..8000 {
        let u = q.control(&x, &r);
        saw_saturation |= u.saturated;
        for w in u.rotor_speeds_radps.iter() {
            assert!(*w >= 0.0 && *w <= p.rotor_speed_max_radps + 1e-9);
        }
        let (t, tau) = q.wrench_map().wrench(&u.rotor_speeds_radps.map(|w| w * w));
        assert!((t - u.thrust_n).abs() < 1e-9 && (tau - u.torque_nm).norm() < 1e-9);
        assert!(u.thrust_n <= p.thrust_to_weight() * p.mass_kg * p.gravity_mps2 + 1e-9);
        x = q.step(&x, k as f64 * dt, dt, &|_| r);
        assert!(x.is_finite());
        max_tilt = max_tilt.max(x.euler()[0].abs()).max(x.euler()[1].abs());
    }
    assert!(saw_saturation);
    // The tilt overshoots the 0.5 rad command limit while the rotors saturate, but never flips.
    assert!(max_tilt < 1.2, "max tilt {max_tilt} rad");
    // It still gets there.
    assert!(
        (x.position() - r.pos).norm() < 0.05,
        "ended at {:?}",
        x.position()
    );
}

#[test]
fn literal_table_order_of_the_attitude_gains_is_available_and_valid() {
    let cfg = QuadrotorConfig {
        gains: PositionYawGains::thesis_literal(),
        ..Default::default()
    };
    let q = Quadrotor::new(&cfg).unwrap();
    // Its fast roll pole (−K_da/J ≈ −5150 rad/s) forces substeps at 1 kHz.
    assert!(q.substeps_for(1e-3) > 1);
    assert_eq!(Quadrotor::thesis().substeps_for(1e-3), 1);
    let bad = QuadrotorConfig {
        gains: PositionYawGains {
            kpp: [f64::NAN, 50.0, 50.0],
            ..PositionYawGains::thesis()
        },
        ..Default::default()
    };
    assert!(matches!(
        Quadrotor::new(&bad),
        Err(WorldError::InvalidConfig(_))
    ));
}
