//! Exact derivatives against central finite differences.

use crate::common::*;
use atoc_nmpc::discrete::Discretization;
use atoc_nmpc::{CostFunction, DdrModel, DdrState, NmpcConfig};
use rand::Rng;

/// The structured step equals `DdrModel::step` (RK4, Algorithm 1) to rounding, also when
/// the sample time needs substeps.
#[test]
fn structured_step_matches_the_model_step() {
    let model = DdrModel::thesis();
    let mut r = rng(1);
    for &ts in &[0.04, 0.01, 0.1, 0.42] {
        let disc = Discretization::new(&model, ts);
        assert_eq!(disc.substeps, model.substeps_for(ts));
        for _ in 0..50 {
            let x = random_state(&mut r);
            let u = [r.random_range(-10.0..10.0), r.random_range(-10.0..10.0)];
            let a = disc.step(&x, &u);
            let b = model
                .step(&x, &nalgebra::Vector2::new(u[0], u[1]), ts)
                .unwrap();
            let scale = 1.0 + b.amax();
            assert!(
                (a - b).amax() <= 1e-12 * scale,
                "ts {ts}: {:e}",
                (a - b).amax()
            );
        }
    }
}

/// `∂f/∂ξ`, `∂f/∂u` of the step against central differences.
#[test]
fn step_jacobians_match_finite_differences() {
    let model = DdrModel::thesis();
    let mut r = rng(2);
    for &ts in &[0.04, 0.1] {
        let disc = Discretization::new(&model, ts);
        let mut vals = vec![Default::default(); disc.n_nodes()];
        for _ in 0..20 {
            let x = random_state(&mut r);
            let u = [r.random_range(-10.0..10.0), r.random_range(-10.0..10.0)];
            disc.step_cached(&x, &u, &mut vals);
            let (a, b) = disc.dense_jacobians(&disc.linearize(&vals));
            let h = 1e-6;
            for c in 0..9 {
                let (mut xp, mut xm) = (x, x);
                xp[c] += h;
                xm[c] -= h;
                let fd = (disc.step(&xp, &u) - disc.step(&xm, &u)) / (2.0 * h);
                let err = (fd - a.column(c)).amax();
                assert!(err <= 1e-7 * (1.0 + fd.amax()), "A col {c}: {err:e}");
            }
            for c in 0..2 {
                let (mut up, mut um) = (u, u);
                up[c] += h;
                um[c] -= h;
                let fd = (disc.step(&x, &up) - disc.step(&x, &um)) / (2.0 * h);
                let err = (fd - b.column(c)).amax();
                assert!(err <= 1e-7 * (1.0 + fd.amax()), "B col {c}: {err:e}");
            }
        }
    }
}

/// Second derivatives of `λ_x x⁺ + λ_y y⁺` (used by the exact-Hessian backward pass)
/// against central differences of the first derivatives.
#[test]
fn pose_curvature_matches_finite_differences() {
    let model = DdrModel::thesis();
    let disc = Discretization::new(&model, 0.04);
    let mut r = rng(3);
    let mut vals = vec![Default::default(); disc.n_nodes()];
    // Variables (θ, w, u) ↔ state index 2..9 and the inputs.
    let first = |x: &DdrState, u: &[f64; 2], lx: f64, ly: f64, vals: &mut Vec<_>| {
        disc.step_cached(x, u, vals);
        let l = disc.linearize(vals);
        let mut g = [0.0; 9];
        g[0] = lx * l.x_th + ly * l.y_th;
        for i in 0..8 {
            g[1 + i] = lx * l.x_z[i] + ly * l.y_z[i];
        }
        g
    };
    for _ in 0..20 {
        let x = random_state(&mut r);
        let u = [r.random_range(-10.0..10.0), r.random_range(-10.0..10.0)];
        let (lx, ly) = (r.random_range(-100.0..100.0), r.random_range(-100.0..100.0));
        disc.step_cached(&x, &u, &mut vals);
        let hm = disc.pose_curvature(&vals, lx, ly);
        let h = 1e-6;
        for c in 0..9 {
            let (mut xp, mut xm, mut up, mut um) = (x, x, u, u);
            if c < 7 {
                xp[2 + c] += h;
                xm[2 + c] -= h;
            } else {
                up[c - 7] += h;
                um[c - 7] -= h;
            }
            let gp = first(&xp, &up, lx, ly, &mut vals);
            let gm = first(&xm, &um, lx, ly, &mut vals);
            for rr in 0..9 {
                let fd = (gp[rr] - gm[rr]) / (2.0 * h);
                let err = (fd - hm[(rr, c)]).abs();
                assert!(
                    err <= 1e-6 * (1.0 + fd.abs()),
                    "H[{rr},{c}] {} vs {fd}",
                    hm[(rr, c)]
                );
            }
        }
    }
}

/// `∇J` (adjoint) against central differences of `J`, on random instances, horizons and
/// inputs, including a sample time with substeps.
#[test]
fn cost_gradient_matches_finite_differences() {
    let model = DdrModel::thesis();
    let mut r = rng(4);
    for (case, &(n, ts)) in [(1usize, 0.04), (7, 0.04), (30, 0.04), (12, 0.1)]
        .iter()
        .enumerate()
    {
        let cfg = NmpcConfig {
            ts_s: ts,
            ..NmpcConfig::default()
        };
        for _ in 0..4 {
            let x = random_state(&mut r);
            let t = random_target(&mut r, 1.0);
            let mut cf = CostFunction::new(&model, &cfg, n, &x, &t).unwrap();
            let u = random_inputs(&mut r, n, -10.0, 10.0);
            let mut g = vec![0.0; 2 * n];
            let j = cf.cost_and_gradient(&u, &mut g);
            assert!((j - cf.cost(&u)).abs() <= 1e-12 * j.abs());
            let h = 1e-5;
            let gmax = g.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            for i in 0..2 * n {
                let (mut up, mut um) = (u.clone(), u.clone());
                up[i] += h;
                um[i] -= h;
                let fd = (cf.cost(&up) - cf.cost(&um)) / (2.0 * h);
                // Truncation O(h²·J''') plus rounding O(ε·J/h).
                let tol = 1e-6 * (1.0 + gmax) + 1e-10 * j / h;
                assert!(
                    (fd - g[i]).abs() <= tol,
                    "case {case} i {i}: {} vs {fd}",
                    g[i]
                );
            }
        }
    }
}

/// The cost is exactly the sum of 6.3.6's terms on ξ(1..N) plus the inputs, evaluated here
/// independently with `DdrModel::step` and the unicycle closed form for the target.
#[test]
fn cost_matches_an_independent_evaluation() {
    let model = DdrModel::thesis();
    let cfg = NmpcConfig::default();
    let w = cfg.weights;
    let mut r = rng(5);
    for _ in 0..10 {
        let n = r.random_range(1..40);
        let x0 = random_state(&mut r);
        let t = random_target(&mut r, 1.0);
        let u = random_inputs(&mut r, n, -10.0, 10.0);
        let mut cf = CostFunction::new(&model, &cfg, n, &x0, &t).unwrap();
        let j = cf.cost(&u);
        let mut x = x0;
        let mut pt = nalgebra::Vector3::new(t.x_m, t.y_m, t.theta_rad);
        let mut expect = 0.0;
        for k in 0..n {
            let uk = nalgebra::Vector2::new(u[2 * k], u[2 * k + 1]);
            x = model.step(&x, &uk, cfg.ts_s).unwrap();
            pt = atoc_control::rk4::step(
                |s| atoc_control::unicycle::derivative(s, t.v_mps, t.omega_radps),
                &pt,
                cfg.ts_s,
            );
            let vw = model.body_speeds(&x);
            expect += w.c_d * ((pt[0] - x[0]).powi(2) + (pt[1] - x[1]).powi(2))
                + w.c_theta * (1.0 - (pt[2] - x[2]).cos().powi(2))
                + w.c_v * (t.v_mps - vw[0]).powi(2)
                + w.c_omega * (t.omega_radps - vw[1]).powi(2)
                + w.r_right * uk[0] * uk[0]
                + w.r_left * uk[1] * uk[1];
        }
        assert!((j - expect).abs() <= 1e-9 * expect, "{j} vs {expect}");
    }
}
