//! The two vehicle filters against the truth: constant-velocity and circular motion, noise,
//! bad input; the unicycle prediction against `atoc_control`'s closed form and its Jacobian
//! against finite differences.

use std::f64::consts::PI;

use atoc_compute_node::camera::ugv_ekf::unicycle_transition;
use atoc_compute_node::camera::{CameraError, UavEkf, UavFilterConfig, UgvEkf, UgvFilterConfig};
use atoc_control::angle::wrap_pi;
use nalgebra::{Matrix3, Vector3, Vector5};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const DT: f64 = 1.0 / 30.0;

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

fn uav_r(sx: f64, sy: f64, sz: f64) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(sx * sx, sy * sy, sz * sz))
}

/// Constant-velocity truth with noisy positions: the velocity converges to the truth, its
/// error stays within the filter's own 4σ, and the velocity variance shrinks to a steady state.
#[test]
fn uav_velocity_converges_on_constant_velocity_truth() {
    let mut f = UavEkf::new(&UavFilterConfig::default()).unwrap();
    let (sx, sy, sz) = (0.01, 0.01, 0.03);
    let r = uav_r(sx, sy, sz);
    let p0 = Vector3::new(1.0, -2.0, 3.0);
    let v = Vector3::new(0.8, -0.5, 0.2);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut traces = Vec::new();
    let mut mean_v = Vector3::zeros();
    let n = 600;
    for k in 0..n {
        let t = k as f64 * DT;
        let noise = Vector3::new(
            sx * gauss(&mut rng),
            sy * gauss(&mut rng),
            sz * gauss(&mut rng),
        );
        f.update(t, &(p0 + v * t + noise), &r).unwrap();
        let p = f.covariance();
        traces.push(p[(3, 3)] + p[(4, 4)] + p[(5, 5)]);
        if k >= n / 2 {
            let err = f.velocity() - v;
            for i in 0..3 {
                let sd = p[(i + 3, i + 3)].sqrt();
                assert!(
                    err[i].abs() < 4.0 * sd,
                    "step {k} axis {i}: error {} vs σ {sd}",
                    err[i]
                );
            }
            mean_v += f.velocity() / (n / 2) as f64;
        }
    }
    // Averaged over 10 s the velocity error is that of a position difference: ~σ_p / 10 s.
    assert!(
        (mean_v - v).norm() < 0.02,
        "mean velocity {mean_v:?} vs {v:?}"
    );
    assert!(traces[traces.len() - 1] < 1e-2 * traces[0]);
    // With a constant step the Riccati recursion from a large prior decreases monotonically.
    for w in traces.windows(2) {
        assert!(
            w[1] <= w[0] * (1.0 + 1e-12),
            "velocity variance grew: {} -> {}",
            w[0],
            w[1]
        );
    }
    // Converged: the last steps change the variance by a tiny relative amount.
    let last = traces.len() - 1;
    assert!((traces[last - 1] - traces[last]).abs() < 1e-6 * traces[last]);
    assert_eq!(f.updates(), n as u64);
    assert_eq!(f.rejected(), 0);
}

/// Exact positions of a constant-velocity truth: the filter's error decays to nothing.
#[test]
fn uav_noise_free_constant_velocity_is_recovered_exactly() {
    let mut f = UavEkf::new(&UavFilterConfig::default()).unwrap();
    let r = uav_r(1e-3, 1e-3, 1e-3);
    let v = Vector3::new(-1.2, 0.4, 0.0);
    for k in 0..900 {
        let t = k as f64 * DT;
        f.update(t, &(v * t), &r).unwrap();
    }
    let t_end = 899.0 * DT;
    assert!((f.velocity() - v).norm() < 1e-6, "{:?}", f.velocity());
    assert!((f.position() - v * t_end).norm() < 1e-6);
    // Extrapolation is p + v·Δt, and P grows.
    let (x, p) = f.predict_to(t_end + 0.5).unwrap();
    let expect = v * (t_end + 0.5);
    assert!((x.fixed_rows::<3>(0) - expect).norm() < 1e-6);
    assert!(p[(0, 0)] > f.covariance()[(0, 0)]);
    assert!(f.predict_to(t_end - 1.0).is_none());
}

/// NaN measurements and time running backwards are refused with a typed error, counted, and
/// leave the filter exactly as it was; the next good measurement is used normally.
#[test]
fn uav_bad_measurements_are_rejected_without_corruption() {
    let mut f = UavEkf::new(&UavFilterConfig::default()).unwrap();
    let r = uav_r(0.01, 0.01, 0.01);
    for k in 0..30 {
        let t = k as f64 * DT;
        f.update(t, &Vector3::new(t, 0.0, 1.0), &r).unwrap();
    }
    let before = (
        f.position(),
        f.velocity(),
        f.covariance(),
        f.stamp_s(),
        f.updates(),
    );
    let t = 30.0 * DT;
    let e = f
        .update(t, &Vector3::new(f64::NAN, 0.0, 1.0), &r)
        .unwrap_err();
    assert!(matches!(e, CameraError::NonFinite { .. }));
    let mut bad_r = r;
    bad_r[(1, 1)] = f64::INFINITY;
    assert!(f.update(t, &Vector3::new(t, 0.0, 1.0), &bad_r).is_err());
    assert!(f.update(f64::NAN, &Vector3::new(t, 0.0, 1.0), &r).is_err());
    let e = f.update(0.1, &Vector3::new(t, 0.0, 1.0), &r).unwrap_err();
    assert!(matches!(e, CameraError::TimeWentBack { .. }));
    let zero_r = Matrix3::zeros() - Matrix3::identity();
    assert_eq!(
        f.update(t, &Vector3::new(t, 0.0, 1.0), &zero_r)
            .unwrap_err(),
        CameraError::NotPositiveDefinite
    );
    assert_eq!(
        before,
        (
            f.position(),
            f.velocity(),
            f.covariance(),
            f.stamp_s(),
            f.updates()
        )
    );
    assert_eq!(f.rejected(), 5);
    f.update(t, &Vector3::new(t, 0.0, 1.0), &r).unwrap();
    assert_eq!(f.updates(), 31);
    assert!(
        f.position()
            .iter()
            .chain(f.velocity().iter())
            .all(|v| v.is_finite())
    );
}

/// A first measurement with NaN leaves the filter uninitialised.
#[test]
fn uav_nan_first_measurement_does_not_initialise() {
    let mut f = UavEkf::new(&UavFilterConfig::default()).unwrap();
    assert!(
        f.update(
            0.0,
            &Vector3::new(0.0, f64::NAN, 0.0),
            &uav_r(0.1, 0.1, 0.1)
        )
        .is_err()
    );
    assert!(!f.is_initialized());
    f.update(0.0, &Vector3::new(1.0, 2.0, 3.0), &uav_r(0.1, 0.1, 0.1))
        .unwrap();
    assert_eq!(f.position(), Vector3::new(1.0, 2.0, 3.0));
    assert_eq!(f.velocity(), Vector3::zeros());
}

#[test]
fn filter_configs_are_validated() {
    let c = UavFilterConfig {
        accel_psd_m2_s3: 0.0,
        ..Default::default()
    };
    assert!(matches!(
        UavEkf::new(&c),
        Err(CameraError::InvalidConfig { .. })
    ));
    let g = UgvFilterConfig {
        initial_speed_std_mps: f64::NAN,
        ..Default::default()
    };
    assert!(matches!(
        UgvEkf::new(&g),
        Err(CameraError::InvalidConfig { .. })
    ));
}

proptest! {
    /// The sinc form of the prediction is the unicycle's exact constant-(v, ω) motion of
    /// `atoc_control::unicycle::exact_motion`, including ω near and at 0.
    #[test]
    fn unicycle_prediction_matches_exact_motion(
        x in -5.0..5.0f64, y in -5.0..5.0f64, th in -10.0..10.0f64,
        v in -2.0..2.0f64, w_exp in -9.0..1.0f64, w_sign in prop::bool::ANY, dt in 0.0..0.5f64,
    ) {
        let w = if w_sign { 10f64.powf(w_exp) } else { -(10f64.powf(w_exp)) };
        let s = Vector5::new(x, y, th, v, w);
        let (next, _) = unicycle_transition(&s, dt);
        let exact = atoc_control::unicycle::exact_motion(&Vector3::new(x, y, th), v, w, dt);
        // exact_motion's v/ω form loses ~|v/ω|·ε for small ω: allow that.
        let tol = 1e-9 + 1e-14 * (v / w).abs();
        for i in 0..3 {
            prop_assert!((next[i] - exact[i]).abs() < tol, "{i}: {} vs {}", next[i], exact[i]);
        }
        prop_assert_eq!(next[3], v);
        prop_assert_eq!(next[4], w);
    }

    /// The analytic Jacobian against central differences of the prediction.
    #[test]
    fn unicycle_jacobian_matches_finite_differences(
        th in -4.0..4.0f64, v in -2.0..2.0f64, w in -3.0..3.0f64, dt in 0.001..0.5f64,
    ) {
        let s = Vector5::new(0.3, -0.7, th, v, w);
        let (_, f) = unicycle_transition(&s, dt);
        let h = 1e-6;
        for j in 0..5 {
            let mut sp = s;
            let mut sm = s;
            sp[j] += h;
            sm[j] -= h;
            let d = (unicycle_transition(&sp, dt).0 - unicycle_transition(&sm, dt).0) / (2.0 * h);
            for i in 0..5 {
                prop_assert!((f[(i, j)] - d[i]).abs() < 1e-6 * (1.0 + d[i].abs()),
                    "F[{i},{j}] = {} vs {}", f[(i, j)], d[i]);
            }
        }
    }
}

/// Straight line at constant speed (a constant-velocity truth) with noisy poses: the
/// velocity converges to the truth within the filter's own uncertainty.
#[test]
fn ugv_velocity_converges_on_straight_line() {
    let mut f = UgvEkf::new(&UgvFilterConfig::default()).unwrap();
    let (sp, sth) = (0.01, 0.01);
    let r = uav_r(sp, sp, sth);
    let (th, v) = (2.4_f64, 0.6);
    let vel = Vector3::new(v * th.cos(), v * th.sin(), 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut var_v = Vec::new();
    let mut mean = nalgebra::Vector2::zeros();
    let n = 600;
    for k in 0..n {
        let t = k as f64 * DT;
        let z = Vector3::new(
            1.0 + vel.x * t + sp * gauss(&mut rng),
            2.0 + vel.y * t + sp * gauss(&mut rng),
            wrap_pi(th + sth * gauss(&mut rng)),
        );
        f.update(t, &z, &r).unwrap();
        var_v.push(f.covariance()[(3, 3)]);
        if k >= n / 2 {
            let x = f.state();
            let sd_v = f.covariance()[(3, 3)].sqrt();
            assert!(
                (x[3] - v).abs() < 4.0 * sd_v,
                "step {k}: v {} vs {v} (σ {sd_v})",
                x[3]
            );
            let sd_th = f.covariance()[(2, 2)].sqrt();
            assert!(wrap_pi(x[2] - th).abs() < 5.0 * sd_th);
            mean += f.velocity_xy() / (n / 2) as f64;
        }
    }
    assert!(
        (mean - vel.xy()).norm() < 0.02,
        "mean velocity {mean:?} vs {:?}",
        vel.xy()
    );
    assert!(var_v[n - 1] < 1e-2 * var_v[0]);
    // The EKF's covariance depends on the state, so it is not monotone, but it settles.
    let tail = &var_v[n / 2..];
    let (lo, hi) = tail
        .iter()
        .fold((f64::MAX, 0.0_f64), |(l, h), v| (l.min(*v), h.max(*v)));
    assert!(hi < 1.1 * lo, "speed variance not settled: {lo} .. {hi}");
}

/// Spinning on a circle through ±π several times: θ stays unwrapped (it counts turns like the
/// truth), and v, ω converge to the truth's.
#[test]
fn ugv_circle_keeps_yaw_unwrapped_and_finds_v_and_omega() {
    let mut f = UgvEkf::new(&UgvFilterConfig::default()).unwrap();
    let (sp, sth) = (0.005, 0.005);
    let r = uav_r(sp, sp, sth);
    let (v, w) = (0.5, 1.0); // R = 0.5 m, one turn per 2π s
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let n = 900; // 30 s ≈ 4.8 turns
    let mut last_th = None;
    let (mut mean_v, mut mean_w, mut m) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let t = k as f64 * DT;
        let th = -3.0 + w * t;
        let truth = Vector3::new(v / w * th.sin(), -v / w * th.cos(), th);
        let z = Vector3::new(
            truth.x + sp * gauss(&mut rng),
            truth.y + sp * gauss(&mut rng),
            wrap_pi(th + sth * gauss(&mut rng)),
        );
        f.update(t, &z, &r).unwrap();
        let x = f.state();
        if let Some(prev) = last_th {
            let step: f64 = x[2] - prev;
            assert!(step.abs() < 0.5, "θ jumped by {step} at step {k}");
        }
        last_th = Some(x[2]);
        if t > 5.0 {
            let sd = |i: usize| f.covariance()[(i, i)].sqrt();
            assert!(
                (x[2] - th).abs() < 5.0 * sd(2),
                "θ {} vs unwrapped truth {th}",
                x[2]
            );
            assert!(
                (x[3] - v).abs() < 4.0 * sd(3),
                "v {} vs {v} (σ {})",
                x[3],
                sd(3)
            );
            assert!(
                (x[4] - w).abs() < 4.0 * sd(4),
                "ω {} vs {w} (σ {})",
                x[4],
                sd(4)
            );
            mean_v += x[3];
            mean_w += x[4];
            m += 1.0;
        }
    }
    assert!((mean_v / m - v).abs() < 0.01, "mean v {}", mean_v / m);
    assert!((mean_w / m - w).abs() < 0.02, "mean ω {}", mean_w / m);
    assert!(
        f.state()[2] > -3.0 + 4.0 * 2.0 * PI,
        "yaw did not count the turns"
    );
}

#[test]
fn ugv_bad_measurements_are_rejected_without_corruption() {
    let mut f = UgvEkf::new(&UgvFilterConfig::default()).unwrap();
    let r = uav_r(0.01, 0.01, 0.01);
    for k in 0..30 {
        let t = k as f64 * DT;
        f.update(t, &Vector3::new(0.5 * t, 0.0, 0.0), &r).unwrap();
    }
    let before = (f.state(), f.covariance(), f.stamp_s(), f.updates());
    let t = 30.0 * DT;
    assert!(matches!(
        f.update(t, &Vector3::new(0.5 * t, 0.0, f64::NAN), &r),
        Err(CameraError::NonFinite { .. })
    ));
    assert!(matches!(
        f.update(0.0, &Vector3::new(0.5 * t, 0.0, 0.0), &r),
        Err(CameraError::TimeWentBack { .. })
    ));
    assert_eq!(
        before,
        (f.state(), f.covariance(), f.stamp_s(), f.updates())
    );
    assert_eq!(f.rejected(), 2);
    f.update(t, &Vector3::new(0.5 * t, 0.0, 0.0), &r).unwrap();
    assert!(f.state().iter().all(|v| v.is_finite()));
}
