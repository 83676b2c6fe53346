//! Wheel-state observer (A.1.11–A.1.15).

use std::f64::consts::PI;

use atoc_control::observer::{
    self, MotorObserver, ObserverConfig, ObserverError, Pole, WheelObserver, WheelStates,
};
use atoc_control::{DdrParams, DdrState, WheelParams, rk4, wheel};
use nalgebra::{Complex, Matrix3, Vector2, Vector3, Vector4};
use proptest::prelude::*;

const CPR: f64 = 4096.0;
const COUNT: f64 = 2.0 * PI / CPR;

fn wheels() -> [(&'static str, WheelParams); 2] {
    [
        ("right", WheelParams::thesis_right()),
        ("left", WheelParams::thesis_left()),
    ]
}

/// Encoder models: exact angle, nearest count, or the count below (a counter's floor, as
/// world-sim reads it).
#[derive(Clone, Copy, PartialEq)]
enum Quant {
    Exact,
    Round,
    Floor,
}

fn measure(q: Quant, theta: f64) -> f64 {
    match q {
        Quant::Exact => theta,
        Quant::Round => (theta / COUNT).round() * COUNT,
        Quant::Floor => (theta / COUNT).floor() * COUNT,
    }
}

/// `[c₂, c₁, c₀]` of `det(sI − A)` from trace, principal minors and determinant.
fn char_poly(a: &Matrix3<f64>) -> [f64; 3] {
    let m = |i: usize, j: usize| a[(i, i)] * a[(j, j)] - a[(i, j)] * a[(j, i)];
    [-a.trace(), m(0, 1) + m(0, 2) + m(1, 2), -a.determinant()]
}

fn sorted(mut v: Vec<Complex<f64>>) -> Vec<Complex<f64>> {
    v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    v
}

fn assert_same_poles(a: &Matrix3<f64>, poles: &[Complex<f64>; 3], what: &str) {
    let ev = sorted(a.complex_eigenvalues().iter().copied().collect());
    let want = sorted(poles.to_vec());
    for (e, w) in ev.iter().zip(&want) {
        assert!(
            (e - w).norm() < 1e-6 * w.norm(),
            "{what}: eigenvalue {e} vs pole {w}"
        );
    }
}

#[test]
fn matrices_and_observability_of_a_1_11() {
    for (name, p) in wheels() {
        let (r, l, k, b, j) = (
            p.resistance_ohm,
            p.inductance_h,
            p.motor_constant,
            p.friction,
            p.inertia_kg_m2,
        );
        // F̄ x̄ + Ḡ v is the motor 3.1.8 with ϑ̇ = ω.
        let x = Vector3::new(0.7, 3.0, -4.0);
        let v = 2.5;
        let want = Vector3::new(
            (v - r * x[0] - k * x[2]) / l,
            x[2],
            (k * x[0] - b * x[2]) / j,
        );
        assert!((observer::augmented_derivative(&p, &x, v) - want).norm() < 1e-12 * want.norm());
        // A.1.14.
        let o = observer::wheel_observability_matrix(&p);
        let closed = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, k / j, 0.0, -b / j);
        assert!((o - closed).norm() < 1e-12 * closed.norm(), "{name}");
        assert_eq!(observer::rank(&o), 3, "{name}");
        assert!((o.determinant() - k / j).abs() < 1e-12 * k / j);
    }
    // A motor with no torque constant: ω never reaches ϑ's dynamics from i: rank 2.
    let dead = WheelParams {
        motor_constant: 0.0,
        ..WheelParams::thesis_right()
    };
    let o = observer::wheel_observability_matrix(&dead);
    assert_eq!(observer::rank(&o), 2);
    let poles = ObserverConfig::default().poles_complex();
    let f = observer::augmented_state_matrix(&dead);
    assert!(matches!(
        observer::ackermann_gain(&f, &observer::output_matrix(), &poles),
        Err(ObserverError::Unobservable { rank: 2 })
    ));
}

#[test]
fn placed_poles_are_the_requested_ones() {
    let configs = [
        ObserverConfig::default(),
        ObserverConfig {
            poles: [
                Pole {
                    re: -120.0,
                    im: 80.0,
                },
                Pole {
                    re: -120.0,
                    im: -80.0,
                },
                Pole::real(-300.0),
            ],
            step_s: 2e-3,
        },
        ObserverConfig {
            poles: [Pole::real(-20.0), Pole::real(-35.0), Pole::real(-60.0)],
            step_s: 0.02,
        },
    ];
    for cfg in &configs {
        cfg.validate().unwrap();
        let poles = cfg.poles_complex();
        for (name, p) in wheels() {
            let o = MotorObserver::new(&p, cfg).unwrap();
            assert_same_poles(&o.error_matrix(), &poles, name);
            assert_same_poles(&o.error_matrix_pi(), &poles, name);
            // The error matrices are the model matrices minus L H̄.
            let h = observer::output_matrix();
            assert!(
                (o.error_matrix() - (observer::augmented_state_matrix(&p) - o.gain() * h)).norm()
                    < 1e-9
            );
            assert!(
                (o.error_matrix_pi() - (observer::pi_driven_state_matrix(&p) - o.gain_pi() * h))
                    .norm()
                    < 1e-9
            );
            // RK4 at the configured step is stable for these poles (6.1.9 in ℂ).
            assert!(rk4::is_stable_step(cfg.step_s, &poles));
        }
    }
}

#[test]
fn default_design_is_fast_and_rk4_stable() {
    let cfg = ObserverConfig::default();
    let poles = cfg.poles_complex();
    let slowest = poles.iter().map(|p| p.norm()).fold(f64::INFINITY, f64::min);
    for (name, p) in wheels() {
        let fastest_loop = wheel::eigenvalues(&p)
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        assert!(
            slowest > 2.5 * fastest_loop,
            "{name}: {slowest} vs {fastest_loop}"
        );
        assert!(poles.iter().all(|p| p.re < 0.0));
    }
    assert!(rk4::is_stable_step(cfg.step_s, &poles));
    assert!(
        cfg.step_s < rk4::max_stable_step_exact(&poles) / 10.0,
        "well inside the region"
    );
}

#[test]
fn bad_designs_are_typed_errors() {
    let base = ObserverConfig::default();
    let with = |poles: [Pole; 3]| ObserverConfig { poles, ..base };
    for poles in [
        [Pole::real(10.0), Pole::real(-1.0), Pole::real(-2.0)],
        [Pole::real(0.0), Pole::real(-1.0), Pole::real(-2.0)],
        [
            Pole {
                re: -100.0,
                im: 50.0,
            },
            Pole::real(-100.0),
            Pole::real(-200.0),
        ],
        [Pole::real(f64::NAN), Pole::real(-1.0), Pole::real(-2.0)],
    ] {
        assert!(
            matches!(with(poles).validate(), Err(ObserverError::BadPoles(_))),
            "{poles:?}"
        );
    }
    for step_s in [0.0, -1e-3, f64::NAN] {
        assert!(matches!(
            ObserverConfig { step_s, ..base }.validate(),
            Err(ObserverError::BadStep(_))
        ));
    }
    // −200 s⁻¹ at 20 ms is hμ = −4: outside RK4's interval.
    let err = ObserverConfig {
        step_s: 0.02,
        ..base
    }
    .validate()
    .unwrap_err();
    assert!(
        matches!(err, ObserverError::UnstableStep { limit_s, .. } if (limit_s - 2.785293563 / 200.0).abs() < 1e-9)
    );
    let bad = WheelParams {
        inductance_h: -1.0,
        ..WheelParams::thesis_right()
    };
    assert!(matches!(
        MotorObserver::new(&bad, &base),
        Err(ObserverError::BadParams(_))
    ));
}

#[test]
fn config_serde() {
    let cfg = ObserverConfig::default();
    let json = serde_json::to_string(&cfg).unwrap();
    assert_eq!(serde_json::from_str::<ObserverConfig>(&json).unwrap(), cfg);
    // Missing fields take the documented defaults; unknown fields are refused.
    assert_eq!(serde_json::from_str::<ObserverConfig>("{}").unwrap(), cfg);
    let partial: ObserverConfig = serde_json::from_str(r#"{"step_s": 0.002}"#).unwrap();
    assert_eq!((partial.step_s, partial.poles), (0.002, cfg.poles));
    assert!(serde_json::from_str::<ObserverConfig>(r#"{"gain": 1}"#).is_err());
}

/// The estimation error of the discrete update is the RK4 image of `ε̇ = (F̄ − LH̄) ε`: on a
/// wheel whose angle is exactly linear in time (a steady state) the interpolated measurement
/// and held input are exact, so `ε_k = R(hA)^k ε₀`, close to `e^{A t} ε₀`.
#[test]
fn error_follows_the_designed_dynamics() {
    let cfg = ObserverConfig::default();
    let h = cfg.step_s;
    for (name, p) in wheels() {
        let omega0 = 7.0;
        let i0 = p.friction * omega0 / p.motor_constant;
        let theta0 = 1.3;
        let eps0 = Vector3::new(0.8, 0.02, -3.0);
        for voltage_known in [true, false] {
            let mut o = MotorObserver::new(&p, &cfg).unwrap();
            let (a, v, e0) = if voltage_known {
                // Open loop at the voltage that holds ω0.
                (
                    o.error_matrix(),
                    Some(p.resistance_ohm * i0 + p.motor_constant * omega0),
                    0.0,
                )
            } else {
                // PI loop at its steady state for ω_d = ω0.
                (
                    o.error_matrix_pi(),
                    None,
                    wheel::steady_state(&p, omega0)[2],
                )
            };
            let truth = |t: f64| Vector3::new(i0, theta0 + omega0 * t, omega0);
            // ϑ̂ starts off by eps0[1]; the reference angle is the measured one.
            o.reset(&(truth(0.0) + eps0), e0, truth(0.0)[1]);
            let mut o2 = o.clone();
            let a_rk4 = {
                let z = a * h;
                Matrix3::identity() + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0
            };
            let mut pred = eps0;
            let steps = 60;
            for k in 1..=steps {
                let t = k as f64 * h;
                o.update(truth(t)[1], omega0, v, h).unwrap();
                pred = a_rk4 * pred;
                let eps = o.estimate() - truth(t);
                assert!(
                    (eps - pred).norm() < 1e-9 * eps0.norm() + 1e-9 * truth(t).norm(),
                    "{name} k={k}: {eps} vs {pred}"
                );
            }
            let t = steps as f64 * h;
            let exact = (a * t).exp() * eps0;
            let eps = o.estimate() - truth(t);
            assert!(
                (eps - exact).norm() < 1e-4 * eps0.norm(),
                "{name}: RK4 vs e^(At): {eps} vs {exact}"
            );
            assert!(eps.norm() < 0.1 * eps0.norm(), "{name}: converging");
            // One long update (substepped at step_s) gives the same estimate.
            o2.update(truth(t)[1], omega0, v, t).unwrap();
            assert_eq!(o2.substeps_for(t), steps);
            assert!(
                (o2.estimate() - o.estimate()).norm() < 1e-2 * eps0.norm(),
                "{name}: long update"
            );
        }
    }
}

/// Truth: the wheel with its angle, `[i, ω, e, ϑ]`, under the PI of 3.1.9. With
/// `zoh_voltage` the PI is a 1 kHz firmware holding its voltage over each sample; otherwise
/// the continuous loop of A.1.4.
fn truth_step(
    p: &WheelParams,
    x: &Vector4<f64>,
    wd: f64,
    dt: f64,
    zoh_voltage: Option<f64>,
) -> Vector4<f64> {
    let f = |y: &Vector4<f64>| {
        let w = Vector3::new(y[0], y[1], y[2]);
        let d = match zoh_voltage {
            None => wheel::derivative(p, &w, wd),
            Some(v) => {
                let m = observer::augmented_derivative(p, &Vector3::new(y[0], y[3], y[1]), v);
                Vector3::new(m[0], m[2], wd - y[1])
            }
        };
        Vector4::new(d[0], d[1], d[2], y[1])
    };
    rk4::step_substeps(f, x, dt, 10)
}

fn set_point(t: f64) -> f64 {
    if t < 0.5 {
        10.0
    } else {
        10.0 + 3.0 * (6.0 * (t - 0.5)).sin()
    }
}

struct Run {
    /// Largest |error| of `[i, ω, e]` after the settle time.
    max_err: Vector3<f64>,
    initial_err: Vector3<f64>,
}

fn run(p: &WheelParams, dt: f64, quant: Quant, voltage_known: bool, settle_s: f64) -> Run {
    let cfg = ObserverConfig::default();
    let mut o = MotorObserver::new(p, &cfg).unwrap();
    let meas = |th: f64| measure(quant, th);
    let mut x = Vector4::new(0.0, 0.0, 0.0, 0.3);
    // Wrong current and speed; the angle and e_i are known.
    o.reset(&Vector3::new(1.0, meas(x[3]), -5.0), x[2], meas(x[3]));
    let initial = o.wheel_state() - Vector3::new(x[0], x[1], x[2]);
    let mut max_err = Vector3::<f64>::zeros();
    let n = (3.0 / dt).round() as usize;
    for k in 0..n {
        let t = k as f64 * dt;
        let wd = set_point(t);
        let v = wheel::pi_voltage(p, &Vector3::new(x[0], x[1], x[2]), wd);
        x = truth_step(p, &x, wd, dt, voltage_known.then_some(v));
        o.update(meas(x[3]), wd, voltage_known.then_some(v), dt)
            .unwrap();
        if t + dt > settle_s {
            let err = o.wheel_state() - Vector3::new(x[0], x[1], x[2]);
            max_err = max_err.zip_map(&err, |m: f64, e: f64| m.max(e.abs()));
        }
    }
    Run {
        max_err,
        initial_err: initial,
    }
}

#[test]
fn converges_to_the_simulated_wheel_with_a_quantized_encoder() {
    // 1 kHz encoder, 4096 counts/rev, PI loop tracking a jump to 10 rad/s then a sinusoid;
    // start 1 A and −5 rad/s off. Measured (both wheels, both input models): |ω̂ − ω| ≤ 0.10
    // rad/s and |î − i| ≤ 0.034 A after 0.1 s, 2.7e-5 for both without quantization.
    for (name, p) in wheels() {
        for (voltage_known, quant) in [
            (true, Quant::Round),
            (false, Quant::Round),
            (false, Quant::Floor),
        ] {
            let r = run(&p, 1e-3, quant, voltage_known, 0.1);
            assert!(r.initial_err[1].abs() > 4.0);
            assert!(
                r.max_err[1] < 0.15,
                "{name} v={voltage_known}: ω error {}",
                r.max_err[1]
            );
            assert!(
                r.max_err[0] < 0.06,
                "{name} v={voltage_known}: i error {}",
                r.max_err[0]
            );
            // e_i from the encoder is off by at most one count (it telescopes).
            assert!(
                r.max_err[2] <= COUNT * (1.0 + 1e-6),
                "{name}: e error {}",
                r.max_err[2]
            );
            // Without quantization the rest is the discretisation: far smaller.
            let exact = run(&p, 1e-3, Quant::Exact, voltage_known, 0.1);
            assert!(
                exact.max_err[1] < 1e-4 && exact.max_err[0] < 1e-4,
                "{name}: {:?}",
                exact.max_err
            );
            assert!(exact.max_err[2] < 1e-9);
            assert!(
                exact.max_err[1] < 0.2 * r.max_err[1],
                "quantization dominates"
            );
        }
    }
}

#[test]
fn converges_at_the_control_rate_without_voltage() {
    // Encoder read only every Ts = 0.04 s, voltage not reported: coarser but still converging
    // (measured |ω̂ − ω| ≤ 0.25 rad/s, |î − i| ≤ 0.033 A after 0.2 s).
    for (name, p) in wheels() {
        let r = run(&p, 0.04, Quant::Floor, false, 0.2);
        assert!(r.max_err[1] < 0.4, "{name}: ω error {}", r.max_err[1]);
        assert!(r.max_err[0] < 0.06, "{name}: i error {}", r.max_err[0]);
        assert!(
            r.max_err[2] <= COUNT * (1.0 + 1e-6),
            "{name}: e error {}",
            r.max_err[2]
        );
    }
}

#[test]
fn first_update_takes_the_encoder_reference() {
    let mut o =
        MotorObserver::new(&WheelParams::thesis_left(), &ObserverConfig::default()).unwrap();
    // A multi-turn counter far from zero: no kick into ω̂.
    o.update(1234.5, 3.0, None, 1e-3).unwrap();
    assert!((o.estimate()[1] - 1234.5).abs() < 1e-5);
    assert!(o.estimate()[2].abs() < 0.1);
    assert!((o.integral_error() - 3.0e-3).abs() < 1e-15);
    o.set_integral_error(0.25);
    assert_eq!(o.wheel_state()[2], 0.25);
}

#[test]
fn bad_updates_are_typed_errors_and_leave_the_estimate() {
    let mut w = WheelObserver::thesis();
    let states = WheelStates::from([0.1, 2.0, 0.3, -0.1, 1.0, 0.2]);
    w.reset(&states, &Vector2::new(5.0, -2.0));
    let before = w.wheel_states();
    let th = Vector2::new(5.0, -2.0);
    let wd = Vector2::new(1.0, 1.0);
    type Case = (Vector2<f64>, Vector2<f64>, Option<Vector2<f64>>, f64);
    let cases: [Case; 6] = [
        (th, wd, None, 0.0),
        (th, wd, None, f64::NAN),
        (th, wd, None, -1e-3),
        (Vector2::new(5.0, f64::NAN), wd, None, 1e-3),
        (th, Vector2::new(f64::INFINITY, 1.0), None, 1e-3),
        (th, wd, Some(Vector2::new(1.0, f64::NAN)), 1e-3),
    ];
    for (t, u, v, dt) in cases {
        let e = w.update(&t, &u, v.as_ref(), dt).unwrap_err();
        assert!(
            matches!(
                e,
                ObserverError::BadStep(_) | ObserverError::NonFinite { .. }
            ),
            "{e}"
        );
        assert_eq!(
            w.wheel_states(),
            before,
            "a refused update must not move either wheel"
        );
    }
    assert!(matches!(
        w.update(&th, &wd, None, 1e9),
        Err(ObserverError::BadStep(_))
    ));
}

#[test]
fn pair_fills_the_agent_state() {
    let p = DdrParams::thesis();
    let mut w = WheelObserver::new(&p, &ObserverConfig::default()).unwrap();
    let states = WheelStates::from([0.1, 2.0, 0.3, -0.1, 1.0, 0.2]);
    let theta = Vector2::new(5.0, -2.0);
    w.reset(&states, &theta);
    assert_eq!(w.wheel_states(), states);
    assert_eq!(w.angles(), theta);
    let wd = Vector2::new(2.5, 0.5);
    let v = w.pi_voltages(&wd);
    let want_r = wheel::pi_voltage(&p.right, &Vector3::new(0.1, 2.0, 0.3), 2.5);
    let want_l = wheel::pi_voltage(&p.left, &Vector3::new(-0.1, 1.0, 0.2), 0.5);
    assert!((v - Vector2::new(want_r, want_l)).norm() < 1e-15);
    let mut xi = DdrState::from_element(7.0);
    w.write_agent_state(&mut xi);
    assert_eq!([xi[0], xi[1], xi[2]], [7.0; 3], "pose untouched");
    assert_eq!(xi.rows(3, 6).into_owned(), states);
    w.set_integral_errors(&Vector2::new(-1.0, -2.0));
    assert_eq!((w.wheel_states()[2], w.wheel_states()[5]), (-1.0, -2.0));
    // The pair is the two single-wheel observers side by side.
    let mut r = w.right().clone();
    let mut l = w.left().clone();
    w.update(&Vector2::new(5.003, -1.999), &wd, None, 1e-3)
        .unwrap();
    r.update(5.003, 2.5, None, 1e-3).unwrap();
    l.update(-1.999, 0.5, None, 1e-3).unwrap();
    assert_eq!(w.right().estimate(), r.estimate());
    assert_eq!(w.left().estimate(), l.estimate());
}

fn pole_set() -> impl Strategy<Value = [Complex<f64>; 3]> {
    prop_oneof![
        (10.0..600.0_f64, 1.2..3.0_f64, 1.2..3.0_f64).prop_map(|(a, f, g)| {
            [
                Complex::new(-a, 0.0),
                Complex::new(-a * f, 0.0),
                Complex::new(-a * f * g, 0.0),
            ]
        }),
        (10.0..400.0_f64, 5.0..300.0_f64, 10.0..600.0_f64).prop_map(|(re, im, c)| {
            [
                Complex::new(-re, im),
                Complex::new(-re, -im),
                Complex::new(-c, 0.0),
            ]
        }),
    ]
}

proptest! {
    #[test]
    fn ackermann_places_any_poles(scale in prop::array::uniform5(0.3..3.0_f64),
                                  kp in 0.01..1.0_f64, poles in pole_set()) {
        let base = WheelParams::thesis_right();
        let p = WheelParams {
            resistance_ohm: base.resistance_ohm * scale[0],
            inductance_h: base.inductance_h * scale[1],
            motor_constant: base.motor_constant * scale[2],
            friction: 1e-4 * scale[3],
            inertia_kg_m2: base.inertia_kg_m2 * scale[4],
            kp,
            ki: 1.0,
        };
        let want = observer::characteristic_coefficients(&poles).unwrap();
        let h = observer::output_matrix();
        for f in [observer::augmented_state_matrix(&p), observer::pi_driven_state_matrix(&p)] {
            let l = observer::ackermann_gain(&f, &h, &poles).unwrap();
            let got = char_poly(&(f - l * h));
            let s = poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
            for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                prop_assert!((g - w).abs() < 1e-9 * s.powi(k as i32 + 1), "c{}: {} vs {}", 2 - k, g, w);
            }
        }
    }
}
