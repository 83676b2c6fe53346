//! Cold-start robustness on far chases: random targets within 1 m of the agent at rest at
//! the origin (Table 8.5), every solve from the thesis's cold start.
//!
//! `CARGO_TARGET_DIR=/work/target-nmpc cargo run --release -p atoc-nmpc --example suite -- [N] [gn] [COUNT] [v]`

use std::time::Instant;

use atoc_nmpc::{
    Clock, DdrModel, DdrState, ExitReason, HessianMode, NmpcConfig, NmpcSolver, TargetState,
    WarmStart,
};
use rand::{Rng, SeedableRng};

struct Wall(Instant);
impl Clock for Wall {
    fn now_s(&self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100);
    let gn = args.get(2).is_some_and(|s| s == "gn");
    let count: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(40);
    let verbose = args.len() > 4;
    let cfg = NmpcConfig {
        max_iterations: 300,
        hessian: if gn {
            HessianMode::GaussNewton
        } else {
            HessianMode::Exact
        },
        ..NmpcConfig::default()
    };
    let mut s = NmpcSolver::new(DdrModel::thesis(), cfg).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let clock = Wall(Instant::now());
    let (mut its, mut times, mut bw, mut fw) = (vec![], vec![], vec![], vec![]);
    let mut bad = 0;
    for i in 0..count {
        let t = TargetState::from_array([
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(0.0..0.3),
            rng.random_range(-0.5..0.5),
        ]);
        // Untimed first solve at this horizon allocates the workspace.
        if i == 0 {
            let _ = s.solve(&DdrState::zeros(), &t, n, WarmStart::Cold, &clock);
        }
        // Solved 5 times (identical results); the fastest time is kept, which filters out
        // other processes on a shared machine.
        let mut r = s
            .solve(&DdrState::zeros(), &t, n, WarmStart::Cold, &clock)
            .unwrap();
        for _ in 0..4 {
            let again = s
                .solve(&DdrState::zeros(), &t, n, WarmStart::Cold, &clock)
                .unwrap();
            assert_eq!(again.inputs, r.inputs);
            if again.status.solve_time_s < r.status.solve_time_s {
                r = again;
            }
        }
        if r.status.exit != ExitReason::Converged {
            bad += 1;
        }
        if verbose {
            println!(
                "{i}: {:?} {:?} it={} J={:.6e} pg={:.2e} t={:.2}ms",
                t.to_array(),
                r.status.exit,
                r.status.iterations,
                r.status.cost,
                r.status.projected_gradient_inf,
                r.status.solve_time_s * 1e3
            );
        }
        its.push(r.status.iterations);
        times.push(r.status.solve_time_s);
        let (b, f) = s.last_passes(n).unwrap();
        bw.push(b);
        fw.push(f);
    }
    its.sort();
    bw.sort();
    fw.sort();
    times.sort_by(f64::total_cmp);
    let q = |p: f64| ((count - 1) as f64 * p) as usize;
    println!(
        "N={n} gn={gn}: iters p50={} p90={} max={}; backward passes p50={} max={}; forward passes p50={} max={}",
        its[q(0.5)],
        its[q(0.9)],
        its[count - 1],
        bw[q(0.5)],
        bw[count - 1],
        fw[q(0.5)],
        fw[count - 1]
    );
    println!(
        "  time p50={:.2} ms p90={:.2} ms max={:.2} ms; not converged {bad}/{count}",
        times[q(0.5)] * 1e3,
        times[q(0.9)] * 1e3,
        times[count - 1] * 1e3
    );
}
