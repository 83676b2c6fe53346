//! The Butterworth low-pass against its closed forms, and the quadrotor projection
//! (3.2.10–3.2.13) on circles, hovering and gaps.

use std::f64::consts::{FRAC_1_SQRT_2, PI, SQRT_2};

use atoc_compute_node::camera::{Butterworth2, CameraError, Projection, ProjectionConfig};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Steady-state amplitude of the filter's response to a unit sine at `f_hz`, fitted over a
/// whole number of periods after the transient (independent of the frequency response code).
fn simulated_gain(f: &mut Butterworth2, f_hz: f64, fs_hz: f64, period_samples: usize) -> f64 {
    let w = 2.0 * PI * f_hz / fs_hz;
    let warm = 2000;
    let n = period_samples * (2000 / period_samples);
    let (mut s, mut c) = (0.0, 0.0);
    for k in 0..warm + n {
        let y = f.step((w * k as f64).sin());
        if k >= warm {
            s += y * (w * k as f64).sin();
            c += y * (w * k as f64).cos();
        }
    }
    2.0 / n as f64 * s.hypot(c)
}

#[test]
fn butterworth_gain_at_dc_and_cutoff_by_simulation() {
    for (fc, fs, period) in [
        (1.0, 30.0, 30),
        (3.0, 30.0, 10),
        (5.0, 100.0, 20),
        (12.5, 100.0, 8),
    ] {
        let mut f = Butterworth2::new(fc, fs).unwrap();
        // Step response settles at 1: DC gain 1.
        let mut y = 0.0;
        for _ in 0..3000 {
            y = f.step(1.0);
        }
        assert!((y - 1.0).abs() < 1e-12, "fc {fc}: step settles at {y}");
        let mut f = Butterworth2::new(fc, fs).unwrap();
        let g = simulated_gain(&mut f, fc, fs, period);
        assert!(
            (g - FRAC_1_SQRT_2).abs() < 1e-6,
            "fc {fc} fs {fs}: gain at cut-off {g}"
        );
        let db = 20.0 * g.log10();
        assert!((db + 3.0103).abs() < 1e-3, "{db} dB");
        // One octave above the cut-off the analog prototype gives 1/√17 (−12.3 dB); the
        // bilinear warp makes the digital filter attenuate more.
        if 2.0 * fc < 0.5 * fs {
            let mut f = Butterworth2::new(fc, fs).unwrap();
            assert!(simulated_gain(&mut f, 2.0 * fc, fs, period / 2) < 1.0 / 17f64.sqrt());
        }
    }
}

proptest! {
    /// Closed forms for every valid (f_c, f_s): H(1) = 1, |H(f_c)| = 1/√2, and
    /// |H(f)| = 1/√(1 + (tan(πf/f_s)/tan(πf_c/f_s))⁴) at any f.
    #[test]
    fn butterworth_matches_closed_form(ratio in 0.002..0.498f64, fs in 1.0..1000.0f64, fr in 0.0..0.499f64) {
        let fc = ratio * fs;
        let f = Butterworth2::new(fc, fs).unwrap();
        let dc = f.response(0.0);
        // Rounding in the coefficients is amplified as 1/ratio² at low cut-offs.
        let dc_tol = 1e-14 / (ratio * ratio);
        prop_assert!((dc.re - 1.0).abs() < dc_tol && dc.im.abs() < dc_tol);
        prop_assert!((f.response(fc).norm() - FRAC_1_SQRT_2).abs() < 1e-9);
        let k = (PI * ratio).tan();
        let q = (PI * fr).tan() / k;
        let expect = 1.0 / (1.0 + q.powi(4)).sqrt();
        prop_assert!((f.response(fr * fs).norm() - expect).abs() < 1e-9);
        // The numerator is b0·(1 + z⁻¹)²: the DC gain fixes it.
        let (b, a) = f.coefficients();
        prop_assert!((b[0] + b[1] + b[2] - (1.0 + a[0] + a[1])).abs() < 1e-12);
    }

    /// Stability: both poles inside the unit circle and the impulse response dies out.
    #[test]
    fn butterworth_is_stable(ratio in 0.002..0.498f64) {
        let mut f = Butterworth2::new(ratio * 100.0, 100.0).unwrap();
        for p in f.poles() {
            prop_assert!(p.norm() < 1.0, "pole {p}");
        }
        let pole = f.poles()[0].norm();
        f.step(1.0);
        let mut tail = 0.0_f64;
        let n = ((30.0 / -pole.ln()).ceil() as usize).max(100);
        for k in 0..n {
            let y = f.step(0.0);
            if k > n - 10 {
                tail = tail.max(y.abs());
            }
        }
        prop_assert!(tail < 1e-9, "impulse response still {tail} after {n} samples");
    }
}

#[test]
fn butterworth_reset_starts_in_steady_state() {
    let mut f = Butterworth2::new(2.0, 30.0).unwrap();
    f.reset(-1.7);
    for _ in 0..50 {
        assert!((f.step(-1.7) + 1.7).abs() < 1e-12);
    }
}

#[test]
fn butterworth_rejects_bad_design() {
    for (fc, fs) in [
        (15.0, 30.0),
        (20.0, 30.0),
        (0.0, 30.0),
        (-1.0, 30.0),
        (f64::NAN, 30.0),
        (1.0, 0.0),
    ] {
        assert!(
            matches!(
                Butterworth2::new(fc, fs),
                Err(CameraError::InvalidConfig { .. })
            ),
            "{fc} {fs}"
        );
    }
}

const FS: f64 = 30.0;
const T: f64 = 1.0 / FS;

fn cfg(cutoff_hz: f64) -> ProjectionConfig {
    ProjectionConfig {
        cutoff_hz,
        ..ProjectionConfig::default()
    }
}

/// DC group delay of the bilinear Butterworth, s: `Σk·b_k/Σb_k − Σk·a_k/Σa_k` samples,
/// which for this design is `1/(√2·tan(πf_cT))`: the lag of its output behind a ramp.
fn ramp_lag_s(fc: f64) -> f64 {
    T / (SQRT_2 * (PI * fc * T).tan())
}

/// Velocities of a circle of radius `r` flown at speed `v` (`dir` = ±1 for the sense),
/// starting at angle `a0`: `[v_x, v_y]` and the true unwrapped heading.
fn circle(v: f64, r: f64, dir: f64, a0: f64, t: f64) -> (f64, f64, f64) {
    let a = a0 + dir * v / r * t;
    let heading = a + dir * PI / 2.0;
    (v * heading.cos(), v * heading.sin(), heading)
}

proptest! {
    /// A circle flown at constant speed: v_t = v, ω_t = ±v/R after the transient, θ_t is the
    /// unwrapped heading delayed by the filter's ramp lag, continuous across ±π for turns.
    #[test]
    fn projection_on_a_circle(v in 0.3..3.0f64, r in 0.5..10.0f64, cw in prop::bool::ANY,
                              fc in 0.5..5.0f64, a0 in -PI..PI) {
        let dir = if cw { -1.0 } else { 1.0 };
        let w = dir * v / r;
        let mut p = Projection::new(&cfg(fc), FS).unwrap();
        let lag = ramp_lag_s(fc);
        let n = 1200;
        let mut prev: Option<f64> = None;
        let mut first = None;
        for k in 0..n {
            let t = k as f64 * T;
            let (vx, vy, heading) = circle(v, r, dir, a0, t);
            let out = p.update(t, vx, vy).unwrap();
            prop_assert!(out.heading_valid);
            prop_assert!((out.v_mps - v).abs() < 1e-12);
            if let Some(q) = prev {
                prop_assert!((out.theta_rad - q).abs() < 2.0 * (w * T).abs() + 1e-9, "θ_t jumped at {k}");
            }
            prev = Some(out.theta_rad);
            first.get_or_insert((out.theta_rad, heading));
            if t > 10.0 {
                let (th0, h0) = first.unwrap();
                // θ_t lives on the branch of its first value; compare against that branch.
                let expect = th0 + (heading - h0) - w * lag;
                prop_assert!((out.theta_rad - expect).abs() < 1e-7, "θ_t {} vs {expect}", out.theta_rad);
                prop_assert!((out.omega_radps - w).abs() < 1e-6 * (1.0 + w.abs()), "ω_t {} vs {w}", out.omega_radps);
            }
        }
        // The unwrapped θ_t counts the turns: its total change is ω·t (no 2π jumps).
        let total = prev.unwrap() - first.unwrap().0;
        prop_assert!((total - w * (n - 1) as f64 * T).abs() < (w * lag).abs() + 1e-6);
    }
}

/// Hovering (planar speed below ε_v, in random directions) holds θ_t at its last heading,
/// ω_t ≈ 0; without the hold (ε_v = 0) the same input drags θ_t around.
#[test]
fn hovering_holds_the_heading() {
    let run = |eps: f64| {
        let mut c = cfg(1.0);
        c.speed_hold_mps = eps;
        let mut p = Projection::new(&c, FS).unwrap();
        let heading: f64 = 2.9;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut worst = (0.0_f64, 0.0_f64);
        for k in 0..450 {
            let t = k as f64 * T;
            let (vx, vy) = if t < 5.0 {
                (0.8 * heading.cos(), 0.8 * heading.sin())
            } else {
                let d: f64 = rng.random_range(-PI..PI);
                let s: f64 = rng.random_range(0.0..0.19);
                (s * d.cos(), s * d.sin())
            };
            let out = p.update(t, vx, vy).unwrap();
            if t >= 5.0 {
                worst.0 = worst.0.max((out.theta_rad - heading).abs());
                worst.1 = worst.1.max(out.omega_radps.abs());
                assert!(out.heading_valid);
            }
        }
        worst
    };
    let (dth, dw) = run(0.2);
    assert!(dth < 1e-9 && dw < 1e-7, "held θ drifted by {dth}, ω {dw}");
    let (dth, _) = run(0.0);
    assert!(
        dth > 0.5,
        "without the hold θ_t should follow the noise ({dth})"
    );
}

#[test]
fn no_heading_until_the_target_moves() {
    let mut p = Projection::new(&cfg(1.0), FS).unwrap();
    for k in 0..10 {
        let out = p.update(k as f64 * T, 0.05, -0.05).unwrap();
        assert!(!out.heading_valid);
        assert_eq!((out.theta_rad, out.omega_radps), (0.0, 0.0));
    }
    let out = p.update(10.0 * T, 0.0, -1.0).unwrap();
    assert!(out.heading_valid);
    assert!((out.theta_rad + PI / 2.0).abs() < 1e-12);
}

/// Missing frames (dropouts): the filter is stepped across the gap on the straight line between
/// headings, so on a circle (θ a ramp) the estimates at the frames that arrive are those of an
/// uninterrupted run, and ω_t over the gap is still v/R.
#[test]
fn gaps_are_bridged_at_the_camera_rate() {
    let (v, r) = (1.0, 2.0);
    let mut full = Projection::new(&cfg(1.0), FS).unwrap();
    let mut gappy = Projection::new(&cfg(1.0), FS).unwrap();
    for k in 0..600 {
        let t = k as f64 * T;
        let (vx, vy, _) = circle(v, r, 1.0, 0.3, t);
        let a = full.update(t, vx, vy).unwrap();
        if k % 3 != 1 && !(200..210).contains(&k) {
            let b = gappy.update(t, vx, vy).unwrap();
            assert!((a.theta_rad - b.theta_rad).abs() < 1e-9, "k {k}");
            if k > 300 {
                assert!(
                    (b.omega_radps - v / r).abs() < 1e-6,
                    "k {k}: ω {}",
                    b.omega_radps
                );
            }
        }
    }
}

#[test]
fn a_long_gap_restarts_the_filter() {
    let mut p = Projection::new(&cfg(1.0), FS).unwrap();
    for k in 0..100 {
        p.update(k as f64 * T, 1.0, 0.0).unwrap();
    }
    let out = p.update(99.0 * T + 0.6, 0.0, 1.0).unwrap();
    assert!((out.theta_rad - PI / 2.0).abs() < 1e-12);
    assert_eq!(out.omega_radps, 0.0);
}

/// Bad input is refused and leaves no trace: the next outputs equal an untouched run's.
#[test]
fn bad_input_is_rejected_without_corruption() {
    let mut a = Projection::new(&cfg(1.0), FS).unwrap();
    let mut b = Projection::new(&cfg(1.0), FS).unwrap();
    for k in 0..60 {
        let t = k as f64 * T;
        let (vx, vy, _) = circle(1.0, 2.0, 1.0, 0.0, t);
        a.update(t, vx, vy).unwrap();
        b.update(t, vx, vy).unwrap();
    }
    assert!(matches!(
        b.update(60.0 * T, f64::NAN, 0.0),
        Err(CameraError::NonFinite { .. })
    ));
    assert!(matches!(
        b.update(10.0 * T, 1.0, 0.0),
        Err(CameraError::TimeWentBack { .. })
    ));
    for k in 60..90 {
        let t = k as f64 * T;
        let (vx, vy, _) = circle(1.0, 2.0, 1.0, 0.0, t);
        assert_eq!(a.update(t, vx, vy).unwrap(), b.update(t, vx, vy).unwrap());
    }
}

#[test]
fn projection_config_is_validated() {
    assert!(Projection::new(&cfg(15.0), FS).is_err());
    let mut c = cfg(1.0);
    c.speed_hold_mps = -0.1;
    assert!(matches!(
        Projection::new(&c, FS),
        Err(CameraError::InvalidConfig { .. })
    ));
}
