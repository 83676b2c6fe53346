//! Solves allocate nothing once their horizon's workspace exists (counting allocator):
//! single starts, multi-starts and budgeted solves alike.

use crate::common::*;
use atoc_nmpc::{Budget, DdrModel, NmpcConfig, NmpcSolver, NoClock, WarmStart};
use atoc_test_support::allocations;

#[global_allocator]
static ALLOC: atoc_test_support::Counting = atoc_test_support::Counting;

#[test]
fn solves_allocate_only_their_first_workspace() {
    let n = 50;
    let mut s = NmpcSolver::new(DdrModel::thesis(), NmpcConfig::default()).unwrap();
    let mut r = rng(5);
    let mut out = vec![0.0; 2 * n];
    let (x, t) = cold_suite_instance(&mut r);
    let (_, first) = allocations(|| {
        s.solve_into(&x, &t, n, WarmStart::MultiStart, &NoClock, &mut out)
            .unwrap()
    });
    assert!(first > 0, "the first solve builds the workspace");
    for _ in 0..5 {
        let (x, t) = cold_suite_instance(&mut r);
        let (st, a) = allocations(|| {
            s.solve_into(&x, &t, n, WarmStart::MultiStart, &NoClock, &mut out)
                .unwrap()
        });
        assert_eq!(a, 0, "multi-start allocated ({st:?})");
        let warm = out.clone();
        let (_, a) = allocations(|| {
            s.solve_budgeted_into(
                &x,
                &t,
                n,
                WarmStart::Sequence(&warm),
                Budget::iterations(2),
                &NoClock,
                &mut out,
            )
            .unwrap()
        });
        assert_eq!(a, 0, "budgeted warm solve allocated");
        let (_, a) = allocations(|| {
            s.start_sequence(atoc_nmpc::StartKind::TurnBackward, &x, &t, n, &mut out)
                .unwrap()
        });
        assert_eq!(a, 0);
    }
}
