//! The multi-start cold solve: better than a single start, reports its winner, honours
//! per-solve budgets, allocates nothing after the first solve.

use crate::common::*;
use atoc_nmpc::{
    Budget, Clock, CostFunction, DdrModel, ExitReason, MULTI_START_PROBE, NmpcConfig, NmpcSolver,
    NoClock, StartKind, WarmStart,
    starts::{MULTI_STARTS, extend_held, probe_horizon},
};

fn solver(cfg: NmpcConfig) -> NmpcSolver {
    NmpcSolver::new(DdrModel::thesis(), cfg).unwrap()
}

const N: usize = 60;
/// The cold-start suite's horizon (`atoc bench nmpc`).
const SUITE_N: usize = 100;

fn big() -> NmpcConfig {
    NmpcConfig {
        max_iterations: 2000,
        ..NmpcConfig::default()
    }
}

/// Over seeded suite instances: the multi-start's reported cost is its inputs' cost
/// (independent evaluation) and its inputs are within the bounds. It no longer finishes the
/// thesis's start by construction (every start is probed on the shorter horizon), so it is
/// compared with the single cold start as a method: lower on some instances, higher on few,
/// and lower in total. At the suite's horizon: at N = 60 the single start is in the best
/// basin on nearly all of these instances.
#[test]
fn multistart_beats_the_single_cold_start_where_the_start_matters() {
    let cfg = big();
    let mut s = solver(cfg);
    let mut r = rng(2026);
    let cases = 40;
    let (mut better, mut worse) = (0, 0);
    let (mut sum_multi, mut sum_single) = (0.0, 0.0);
    for case in 0..cases {
        let (x, t) = cold_suite_instance(&mut r);
        let multi = s
            .solve(&x, &t, SUITE_N, WarmStart::MultiStart, &NoClock)
            .unwrap();
        let mut cf = CostFunction::new(&DdrModel::thesis(), &cfg, SUITE_N, &x, &t).unwrap();
        let j = cf.cost(&multi.inputs);
        assert!(
            (j - multi.status.cost).abs() <= 1e-12 * (1.0 + j),
            "case {case}"
        );
        assert!(multi.inputs.iter().all(|u| (-10.0..=10.0).contains(u)));
        let single = s.solve(&x, &t, SUITE_N, WarmStart::Cold, &NoClock).unwrap();
        let (m, c) = (multi.status.cost, single.status.cost);
        sum_multi += m;
        sum_single += c;
        if m < c * (1.0 - 1e-6) {
            better += 1;
        } else if m > c * (1.0 + 1e-6) {
            worse += 1;
        }
    }
    assert!(
        better > 2 * worse,
        "better on {better}, worse on {worse} of {cases}"
    );
    assert!(worse * 8 <= cases, "worse on {worse} of {cases}");
    assert!(sum_multi < sum_single, "{sum_multi} vs {sum_single}");
}

/// The winner and cost the status reports, recomputed from single solves: every start for
/// the probe's iterations on the probe horizon, the best two of those extended to the
/// horizon (last input held) and finished; the lowest final cost wins (bit for bit the
/// same solves).
#[test]
fn the_status_names_the_winning_start() {
    let mut s = solver(big());
    let mut probe = solver(NmpcConfig {
        max_iterations: MULTI_START_PROBE,
        ..NmpcConfig::default()
    });
    let m = probe_horizon(N);
    assert!(m < N);
    let mut r = rng(7);
    let mut start = vec![0.0; 2 * m];
    let mut long = vec![0.0; 2 * N];
    let mut winners = std::collections::BTreeSet::new();
    for _ in 0..12 {
        let (x, t) = cold_suite_instance(&mut r);
        let multi = s.solve(&x, &t, N, WarmStart::MultiStart, &NoClock).unwrap();
        let mut probed = Vec::new();
        for kind in &MULTI_STARTS {
            probe.start_sequence(*kind, &x, &t, m, &mut start).unwrap();
            let p = probe
                .solve(&x, &t, m, WarmStart::Sequence(&start), &NoClock)
                .unwrap();
            probed.push((*kind, p));
        }
        // Stable: ties keep the earlier start.
        probed.sort_by(|a, b| a.1.status.cost.total_cmp(&b.1.status.cost));
        let mut best: Option<(StartKind, f64)> = None;
        for (kind, p) in probed.iter().take(atoc_nmpc::MULTI_START_FINALISTS) {
            extend_held(&p.inputs, &mut long);
            let cost = s
                .solve(&x, &t, N, WarmStart::Sequence(&long), &NoClock)
                .unwrap()
                .status
                .cost;
            if best.is_none_or(|b| cost < b.1) {
                best = Some((*kind, cost));
            }
        }
        assert_eq!(Some((multi.status.start, multi.status.cost)), best);
        winners.insert(multi.status.start);
    }
    assert!(winners.len() >= 2, "one start always wins: {winners:?}");
}

/// A cold solve as the thesis starts it reports the upper start; a warm one the given.
#[test]
fn single_starts_report_their_start() {
    let mut s = solver(NmpcConfig::default());
    let (x, t) = cold_suite_instance(&mut rng(3));
    let cold = s.solve(&x, &t, 20, WarmStart::Cold, &NoClock).unwrap();
    assert_eq!(cold.status.start, StartKind::Upper);
    let warm = s
        .solve(&x, &t, 20, WarmStart::Sequence(&cold.inputs), &NoClock)
        .unwrap();
    assert_eq!(warm.status.start, StartKind::Given);
}

/// A clock that advances by a fixed step on every read.
struct Ticking(std::cell::Cell<f64>, f64);
impl Clock for Ticking {
    fn now_s(&self) -> f64 {
        let t = self.0.get() + self.1;
        self.0.set(t);
        t
    }
}

/// Tiny budgets: the solve returns within them, with bounded inputs whose cost is the one
/// reported and no higher than its best start's.
#[test]
fn a_tiny_budget_returns_in_budget_with_a_bounded_control() {
    let mut s = solver(NmpcConfig::default());
    let mut r = rng(11);
    for _ in 0..6 {
        let (x, t) = cold_suite_instance(&mut r);
        let full = s
            .solve(&x, &t, 100, WarmStart::MultiStart, &NoClock)
            .unwrap();
        for it in [0, 1, 4] {
            let b = s
                .solve_budgeted(
                    &x,
                    &t,
                    100,
                    WarmStart::MultiStart,
                    Budget::iterations(it),
                    &NoClock,
                )
                .unwrap();
            assert!(b.status.iterations <= it, "{:?}", b.status);
            if full.status.iterations > it {
                assert_eq!(b.status.exit, ExitReason::BudgetExhausted);
            }
            assert!(
                b.inputs
                    .iter()
                    .all(|u| (-10.0..=10.0).contains(u) && u.is_finite())
            );
            let mut cf = CostFunction::new(&DdrModel::thesis(), s.config(), 100, &x, &t).unwrap();
            assert!((cf.cost(&b.inputs) - b.status.cost).abs() <= 1e-12 * (1.0 + b.status.cost));
            assert!(b.status.cost >= full.status.cost * (1.0 - 1e-12) || it > 0);
        }
        // Time: each clock read advances 0.1 ms; a 0.35 ms budget stops the solve before an
        // iteration that would end past it.
        for budget_s in [0.0, 3.5e-4, 1e-3] {
            let clock = Ticking(std::cell::Cell::new(0.0), 1e-4);
            let b = s
                .solve_budgeted(
                    &x,
                    &t,
                    100,
                    WarmStart::MultiStart,
                    Budget::time_s(budget_s),
                    &clock,
                )
                .unwrap();
            assert_eq!(b.status.exit, ExitReason::BudgetExhausted, "{:?}", b.status);
            // Every read costs a tick: past the budget are at most the reads that end the
            // solve (the first start's set-up and check, the final one): the last check saw
            // room for the iteration it began.
            assert!(
                b.status.solve_time_s <= budget_s + 3e-4 + 1e-12,
                "{:?}",
                b.status
            );
            assert!(b.inputs.iter().all(|u| (-10.0..=10.0).contains(u)));
        }
    }
    let bad = s.solve_budgeted(
        &atoc_nmpc::DdrState::zeros(),
        &atoc_nmpc::TargetState::from_array([1.0, 0.0, 0.0, 0.0, 0.0]),
        10,
        WarmStart::MultiStart,
        Budget::time_s(f64::NAN),
        &NoClock,
    );
    assert!(matches!(bad, Err(atoc_nmpc::NmpcError::BadSetting { .. })));
}
