//! The solver against first-order optimality, an independent reference method, itself
//! (cold vs warm, determinism) and bad inputs.

use crate::common::*;
use atoc_nmpc::reference::{ReferenceOptions, spectral_projected_gradient};
use atoc_nmpc::{
    Clock, CostFunction, DdrModel, DdrState, ExitReason, HessianMode, NmpcConfig, NmpcError,
    NmpcSolver, NoClock, Solution, TargetState, WarmStart, cold_start, shift_warm_start,
};
use proptest::prelude::*;
use rand::Rng;

fn solver(cfg: NmpcConfig) -> NmpcSolver {
    NmpcSolver::new(DdrModel::thesis(), cfg).unwrap()
}

/// KKT of the box-constrained problem at `sol`, checked on `CostFunction`'s gradient: free
/// inputs have a vanishing gradient, inputs at a bound a gradient pushing outward.
fn assert_kkt(cfg: &NmpcConfig, n: usize, x: &DdrState, t: &TargetState, sol: &Solution) {
    let st = &sol.status;
    assert_eq!(st.exit, ExitReason::Converged, "{st:?}");
    let tol = cfg.tolerance * (1.0 + st.cost);
    assert!(st.projected_gradient_inf <= tol);
    let mut cf = CostFunction::new(&DdrModel::thesis(), cfg, n, x, t).unwrap();
    let mut g = vec![0.0; 2 * n];
    let j = cf.cost_and_gradient(&sol.inputs, &mut g);
    assert!(
        (j - st.cost).abs() <= 1e-12 * (1.0 + j),
        "reported cost {} vs {j}",
        st.cost
    );
    let (lo, hi) = (cfg.omega_min_radps, cfg.omega_max_radps);
    for (i, (&u, &gi)) in sol.inputs.iter().zip(&g).enumerate() {
        assert!((lo..=hi).contains(&u), "input {i} = {u} outside the bounds");
        if u == lo {
            assert!(
                gi >= -tol,
                "input {i} at the lower bound with gradient {gi}"
            );
        } else if u == hi {
            assert!(gi <= tol, "input {i} at the upper bound with gradient {gi}");
        } else {
            // Interior: the projected step is min(|g|, distance to the bound).
            let room = if gi > 0.0 { u - lo } else { hi - u };
            assert!(
                gi.abs().min(room) <= tol,
                "interior input {i} with gradient {gi}"
            );
        }
    }
}

#[test]
fn solutions_satisfy_kkt_on_random_instances() {
    let mut r = rng(21);
    for &hess in &[HessianMode::Exact, HessianMode::GaussNewton] {
        let cfg = NmpcConfig {
            hessian: hess,
            max_iterations: 500,
            ..NmpcConfig::default()
        };
        let mut s = solver(cfg);
        for &n in &[1usize, 4, 15, 40] {
            for case in 0..4 {
                let (x, t) = if case % 2 == 0 {
                    tracking_instance(&mut r)
                } else {
                    (random_state(&mut r), random_target(&mut r, 0.6))
                };
                let sol = s.solve(&x, &t, n, WarmStart::Cold, &NoClock).unwrap();
                assert_kkt(&cfg, n, &x, &t, &sol);
                let u0 = random_inputs(&mut r, n, -10.0, 10.0);
                let sol = s
                    .solve(&x, &t, n, WarmStart::Sequence(&u0), &NoClock)
                    .unwrap();
                assert_kkt(&cfg, n, &x, &t, &sol);
            }
        }
    }
}

/// Substeps (Algorithm 1): a sample time past the RK4 bound still solves to KKT.
#[test]
fn long_sample_time_with_substeps_solves() {
    let cfg = NmpcConfig {
        ts_s: 0.1,
        ..NmpcConfig::default()
    };
    let mut s = solver(cfg);
    let mut r = rng(22);
    for _ in 0..3 {
        let (x, t) = tracking_instance(&mut r);
        let sol = s.solve(&x, &t, 20, WarmStart::Cold, &NoClock).unwrap();
        assert_kkt(&cfg, 20, &x, &t, &sol);
    }
}

/// The independent first-order method, started from the same cold start on tracking
/// instances, reaches the same cost and inputs.
#[test]
fn agrees_with_the_reference_solver_from_the_same_start() {
    let model = DdrModel::thesis();
    let cfg = NmpcConfig {
        tolerance: 1e-10,
        ..NmpcConfig::default()
    };
    let mut s = solver(cfg);
    let mut r = rng(23);
    for case in 0..8 {
        let n = [5usize, 10, 20, 40][case % 4];
        let (x, t) = tracking_instance(&mut r);
        let mut cf = CostFunction::new(&model, &cfg, n, &x, &t).unwrap();
        let ours = s.solve(&x, &t, n, WarmStart::Cold, &NoClock).unwrap();
        assert_eq!(ours.status.exit, ExitReason::Converged);
        let opts = ReferenceOptions {
            max_iterations: 50_000,
            tolerance: 1e-9,
        };
        let reference = spectral_projected_gradient(&mut cf, &cold_start(n, 10.0), opts).unwrap();
        assert!(
            reference.converged,
            "reference did not converge: {reference:?}"
        );
        let j = ours.status.cost;
        assert!(
            (reference.cost - j).abs() <= 1e-9 * (1.0 + j),
            "case {case}: reference {} vs ours {j}",
            reference.cost
        );
        for (a, b) in reference.inputs.iter().zip(&ours.inputs) {
            assert!((a - b).abs() <= 1e-3, "inputs differ: {a} vs {b}");
        }
    }
}

/// Started from our solution on chase instances (far, saturated, non-convex), the
/// reference method run to a much tighter residual finds no further descent.
#[test]
fn reference_solver_finds_no_descent_from_our_solutions() {
    let model = DdrModel::thesis();
    let cfg = NmpcConfig::default();
    let mut s = solver(cfg);
    let mut r = rng(28);
    for case in 0..6 {
        let n = [30usize, 60][case % 2];
        let (x, t) = (random_state(&mut r), random_target(&mut r, 1.0));
        let ours = s.solve(&x, &t, n, WarmStart::Cold, &NoClock).unwrap();
        assert_eq!(ours.status.exit, ExitReason::Converged);
        let mut cf = CostFunction::new(&model, &cfg, n, &x, &t).unwrap();
        let opts = ReferenceOptions {
            max_iterations: 3_000,
            tolerance: 1e-13,
        };
        let polish = spectral_projected_gradient(&mut cf, &ours.inputs, opts).unwrap();
        assert!(polish.iterations > 0 || ours.status.projected_gradient_inf <= 1e-13);
        let j = ours.status.cost;
        assert!(
            polish.cost >= j - 1e-9 * (1.0 + j),
            "case {case}: reference descended from {j} to {}",
            polish.cost
        );
    }
}

#[test]
fn cold_and_warm_starts_reach_the_same_cost_on_tracking() {
    let mut s = solver(NmpcConfig::default());
    let mut r = rng(24);
    for _ in 0..8 {
        let n = r.random_range(5..60);
        let (x, t) = tracking_instance(&mut r);
        let cold = s.solve(&x, &t, n, WarmStart::Cold, &NoClock).unwrap();
        // A warm start from a perturbed solution, as after a shift.
        let mut warm = vec![0.0; 2 * n];
        shift_warm_start(&cold.inputs, &mut warm);
        for w in warm.iter_mut() {
            *w = (*w + r.random_range(-0.5..0.5)).clamp(-10.0, 10.0);
        }
        let hot = s
            .solve(&x, &t, n, WarmStart::Sequence(&warm), &NoClock)
            .unwrap();
        assert_eq!(cold.status.exit, ExitReason::Converged);
        assert_eq!(hot.status.exit, ExitReason::Converged);
        let j = cold.status.cost;
        assert!(
            (hot.status.cost - j).abs() <= 1e-6 * (1.0 + j),
            "{} vs {j}",
            hot.status.cost
        );
    }
}

/// Iterates are feasible and the cost never increases: the best after k iterations is
/// within the bounds and no worse than after k − 1.
#[test]
fn every_iterate_is_feasible_and_descends() {
    let mut r = rng(25);
    for _ in 0..3 {
        let (x, t) = (random_state(&mut r), random_target(&mut r, 1.0));
        let u0 = random_inputs(&mut r, 30, -10.0, 10.0);
        let mut cf =
            CostFunction::new(&DdrModel::thesis(), &NmpcConfig::default(), 30, &x, &t).unwrap();
        let mut last = cf.cost(&u0);
        for k in 1..15 {
            let mut s = solver(NmpcConfig {
                max_iterations: k,
                ..NmpcConfig::default()
            });
            let sol = s
                .solve(&x, &t, 30, WarmStart::Sequence(&u0), &NoClock)
                .unwrap();
            assert!(sol.inputs.iter().all(|u| (-10.0..=10.0).contains(u)));
            assert!(sol.status.cost <= last, "iteration {k} increased the cost");
            assert!((cf.cost(&sol.inputs) - sol.status.cost).abs() <= 1e-12 * (1.0 + last));
            last = sol.status.cost;
        }
    }
}

#[test]
fn solves_are_deterministic() {
    let mut r = rng(26);
    let (x, t) = (random_state(&mut r), random_target(&mut r, 1.0));
    let u0 = random_inputs(&mut r, 25, -10.0, 10.0);
    let mut a = solver(NmpcConfig::default());
    let first = a
        .solve(&x, &t, 25, WarmStart::Sequence(&u0), &NoClock)
        .unwrap();
    // Same solver after other work at the same and other horizons, and a fresh solver.
    let _ = a
        .solve(&t_state(), &t, 25, WarmStart::Cold, &NoClock)
        .unwrap();
    let _ = a.solve(&x, &t, 7, WarmStart::Cold, &NoClock).unwrap();
    let again = a
        .solve(&x, &t, 25, WarmStart::Sequence(&u0), &NoClock)
        .unwrap();
    let fresh = solver(NmpcConfig::default())
        .solve(&x, &t, 25, WarmStart::Sequence(&u0), &NoClock)
        .unwrap();
    for other in [&again, &fresh] {
        assert_eq!(first.status, other.status);
        assert!(
            first
                .inputs
                .iter()
                .zip(&other.inputs)
                .all(|(p, q)| p.to_bits() == q.to_bits())
        );
    }
}

fn t_state() -> DdrState {
    DdrState::from([0.3, -0.2, 1.0, 0.0, 2.0, 0.0, 0.0, -1.0, 0.0])
}

/// A clock that advances by a fixed tick on every read.
struct Ticking(std::cell::Cell<f64>);
impl Clock for Ticking {
    fn now_s(&self) -> f64 {
        let t = self.0.get() + 1e-3;
        self.0.set(t);
        t
    }
}

#[test]
fn budgets_stop_the_solve() {
    let mut r = rng(27);
    let (x, t) = (random_state(&mut r), random_target(&mut r, 1.0));
    let u0 = random_inputs(&mut r, 60, -10.0, 10.0);
    let cfg = NmpcConfig {
        max_time_s: Some(2.5e-3),
        ..NmpcConfig::default()
    };
    let clock = Ticking(std::cell::Cell::new(0.0));
    let sol = solver(cfg)
        .solve(&x, &t, 60, WarmStart::Sequence(&u0), &clock)
        .unwrap();
    assert_eq!(sol.status.exit, ExitReason::TimeBudget);
    assert!(sol.status.solve_time_s > 2.5e-3 && sol.status.iterations >= 1);
    let cfg = NmpcConfig {
        max_iterations: 2,
        ..NmpcConfig::default()
    };
    let sol = solver(cfg)
        .solve(&x, &t, 60, WarmStart::Sequence(&u0), &NoClock)
        .unwrap();
    assert_eq!(sol.status.exit, ExitReason::MaxIterations);
    assert_eq!(sol.status.iterations, 2);
    assert_eq!(sol.status.solve_time_s, 0.0);
}

#[test]
fn bad_inputs_are_typed_errors() {
    let model = DdrModel::thesis();
    let good = NmpcConfig::default();
    let x = DdrState::zeros();
    let t = TargetState::from_array([0.5, 0.2, 0.0, 0.1, 0.0]);
    let mut s = solver(good);
    let c = &NoClock;
    assert!(matches!(
        s.solve(&x, &t, 0, WarmStart::Cold, c),
        Err(NmpcError::HorizonOutOfRange {
            horizon: 0,
            max: 200
        })
    ));
    assert!(matches!(
        s.solve(&x, &t, 201, WarmStart::Cold, c),
        Err(NmpcError::HorizonOutOfRange { horizon: 201, .. })
    ));
    let mut xn = x;
    xn[4] = f64::NAN;
    assert!(matches!(
        s.solve(&xn, &t, 5, WarmStart::Cold, c),
        Err(NmpcError::NonFinite { .. })
    ));
    let mut tn = t;
    tn.omega_radps = f64::INFINITY;
    assert!(matches!(
        s.solve(&x, &tn, 5, WarmStart::Cold, c),
        Err(NmpcError::NonFinite { .. })
    ));
    let short = vec![0.0; 9];
    assert!(matches!(
        s.solve(&x, &t, 5, WarmStart::Sequence(&short), c),
        Err(NmpcError::WarmStartLength {
            expected: 10,
            got: 9
        })
    ));
    let mut nan_ws = vec![0.0; 10];
    nan_ws[3] = f64::NAN;
    assert!(matches!(
        s.solve(&x, &t, 5, WarmStart::Sequence(&nan_ws), c),
        Err(NmpcError::NonFinite { .. })
    ));
    let mut out = vec![0.0; 3];
    assert!(matches!(
        s.solve_into(&x, &t, 5, WarmStart::Cold, c, &mut out),
        Err(NmpcError::BufferLength { .. })
    ));
    for (lo, hi) in [
        (10.0, -10.0),
        (1.0, 1.0),
        (f64::NAN, 1.0),
        (-1.0, f64::INFINITY),
    ] {
        let cfg = NmpcConfig {
            omega_min_radps: lo,
            omega_max_radps: hi,
            ..good
        };
        assert!(matches!(
            NmpcSolver::new(model.clone(), cfg),
            Err(NmpcError::BadBounds { .. })
        ));
        assert!(matches!(
            CostFunction::new(&model, &cfg, 3, &x, &t),
            Err(NmpcError::BadBounds { .. })
        ));
    }
    for ts in [0.0, -0.04, f64::NAN, f64::INFINITY, 1e6] {
        let cfg = NmpcConfig { ts_s: ts, ..good };
        assert!(matches!(
            NmpcSolver::new(model.clone(), cfg),
            Err(NmpcError::BadTs { .. })
        ));
    }
    let mut w = good.weights;
    w.r_left = 0.0;
    let cfg = NmpcConfig { weights: w, ..good };
    assert!(matches!(
        NmpcSolver::new(model.clone(), cfg),
        Err(NmpcError::BadWeight { name: "r_left", .. })
    ));
    w = good.weights;
    w.c_d = -1.0;
    let cfg = NmpcConfig { weights: w, ..good };
    assert!(matches!(
        NmpcSolver::new(model.clone(), cfg),
        Err(NmpcError::BadWeight { name: "c_d", .. })
    ));
    for cfg in [
        NmpcConfig {
            max_horizon: 0,
            ..good
        },
        NmpcConfig {
            max_iterations: 0,
            ..good
        },
        NmpcConfig {
            tolerance: 0.0,
            ..good
        },
        NmpcConfig {
            max_time_s: Some(-1.0),
            ..good
        },
    ] {
        assert!(matches!(
            NmpcSolver::new(model.clone(), cfg),
            Err(NmpcError::BadSetting { .. })
        ));
    }
    let mut cf = CostFunction::new(&model, &good, 3, &x, &t).unwrap();
    assert!(cf.cost(&[0.0; 5]).is_nan());
    assert!(matches!(
        cf.try_cost(&[0.0; 5]),
        Err(NmpcError::BufferLength { .. })
    ));
    let mut g = [0.0; 6];
    assert!(matches!(
        cf.try_cost_and_gradient(&[0.0; 6], &mut g[..4]),
        Err(NmpcError::BufferLength { .. })
    ));
}

/// Absurd but finite states do not panic: the solve ends with a status.
#[test]
fn extreme_states_end_with_a_status() {
    let mut s = solver(NmpcConfig::default());
    let t = TargetState::from_array([0.2, 0.1, 0.0, 0.1, 0.0]);
    for big in [1e8, 1e150, 1e300] {
        let x = DdrState::from([big, -big, big, big, -big, big, big, big, -big]);
        let sol = s.solve(&x, &t, 10, WarmStart::Cold, &NoClock).unwrap();
        assert!(sol.inputs.iter().all(|u| (-10.0..=10.0).contains(u)));
    }
}

#[test]
fn warm_start_outside_the_bounds_is_projected() {
    let mut s = solver(NmpcConfig::default());
    let x = DdrState::zeros();
    let t = TargetState::from_array([0.2, 0.1, 0.0, 0.1, 0.0]);
    let wild = vec![55.0; 20];
    let a = s
        .solve(&x, &t, 10, WarmStart::Sequence(&wild), &NoClock)
        .unwrap();
    let b = s.solve(&x, &t, 10, WarmStart::Cold, &NoClock).unwrap();
    assert_eq!(a.inputs, b.inputs);
    let start_aside = |st: &atoc_nmpc::SolveStatus| atoc_nmpc::SolveStatus {
        start: atoc_nmpc::StartKind::Given,
        ..*st
    };
    assert_eq!(start_aside(&a.status), start_aside(&b.status));
}

#[test]
fn shift_moves_by_one_stage_and_repeats_the_last() {
    let prev = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let mut out = [0.0; 6];
    shift_warm_start(&prev, &mut out);
    assert_eq!(out, [3.0, 4.0, 5.0, 6.0, 5.0, 6.0]);
    let mut longer = [0.0; 8];
    shift_warm_start(&prev, &mut longer);
    assert_eq!(longer, [3.0, 4.0, 5.0, 6.0, 5.0, 6.0, 5.0, 6.0]);
    let mut shorter = [0.0; 2];
    shift_warm_start(&prev, &mut shorter);
    assert_eq!(shorter, [3.0, 4.0]);
    let mut one = [0.0; 2];
    shift_warm_start(&[7.0, 8.0], &mut one);
    assert_eq!(one, [7.0, 8.0]);
}

#[test]
fn config_serde_round_trip_and_strictness() {
    let cfg = NmpcConfig {
        tolerance: 3e-9,
        hessian: HessianMode::GaussNewton,
        ..NmpcConfig::default()
    };
    let text = toml::to_string(&cfg).unwrap();
    let back: NmpcConfig = toml::from_str(&text).unwrap();
    assert_eq!(cfg, back);
    let partial: NmpcConfig = toml::from_str("ts_s = 0.05\n[weights]\nc_v = 3.0\n").unwrap();
    assert_eq!(partial.ts_s, 0.05);
    assert_eq!(partial.weights.c_v, 3.0);
    assert_eq!(partial.weights.c_d, 1.2e4);
    assert!(toml::from_str::<NmpcConfig>("tolerence = 1e-6\n").is_err());
    assert!(toml::from_str::<NmpcConfig>("[weights]\nc_x = 1.0\n").is_err());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]
    /// Any instance: the solution is within the bounds and KKT.
    #[test]
    fn kkt_for_arbitrary_instances(
        seed in 0u64..10_000,
        n in 1usize..25,
        dist in 0.05f64..1.5,
    ) {
        let mut r = rng(seed);
        let x = random_state(&mut r);
        let t = random_target(&mut r, dist);
        let cfg = NmpcConfig { max_iterations: 1000, ..NmpcConfig::default() };
        let mut s = solver(cfg);
        let sol = s.solve(&x, &t, n, WarmStart::Cold, &NoClock).unwrap();
        assert_kkt(&cfg, n, &x, &t, &sol);
    }
}

/// Solver pools move solvers into worker threads.
#[test]
fn solver_and_cost_function_are_send() {
    fn assert_send<T: Send>() {}
    assert_send::<NmpcSolver>();
    assert_send::<CostFunction>();
}
