//! Solve-time figures on this machine (release build):
//! `CARGO_TARGET_DIR=/work/target-nmpc cargo run --release -p atoc-nmpc --example timing [-- loop]`
//!
//! 1. Cold solves (every input at the upper bound, thesis 8.1) from Table 8.5's initial
//!    state, N = 10, 30, 60, 100, on fixed targets (the bench's arc start first):
//!    iterations, backward (Riccati) passes, median and minimum time of 20 repeats (the
//!    first, allocating solve is not timed; the minimum filters out other processes on a
//!    shared machine).
//! 2. Closed loop: the plant is the same model (`DdrModel::step`), the first input is
//!    applied, the solution shifted and the problem re-solved, 400 steps (16 s); the target
//!    moves at constant (v, ω) along a circle. Warm-step percentiles per N.

use std::time::Instant;

use atoc_control::unicycle::exact_motion;
use atoc_nmpc::{
    Clock, DdrModel, DdrState, ExitReason, NmpcConfig, NmpcSolver, TargetState, WarmStart,
    shift_warm_start,
};
use nalgebra::{Vector2, Vector3};

struct Wall(Instant);
impl Clock for Wall {
    fn now_s(&self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

fn pct(v: &[f64], p: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

const HORIZONS: [usize; 4] = [10, 30, 60, 100];

fn cold(solver: &mut NmpcSolver, clock: &Wall) {
    let x0 = DdrState::zeros();
    let cases = [
        ("bench arc", [0.4, 0.3, 0.0, 0.2, 0.25]),
        ("ahead", [1.0, 0.5, 0.3, 0.2, 0.2]),
        ("left", [0.5, 0.5, 1.5, 0.2, 0.3]),
        ("behind", [-0.5, 0.3, 3.0, 0.2, -0.2]),
        ("side", [0.0, 0.3, 0.0, 0.2, 0.0]),
        ("near", [0.05, 0.02, 0.1, 0.2, 0.1]),
        ("right-back", [-0.3, -0.4, -2.0, 0.15, 0.4]),
    ];
    println!("cold solves, converged to ‖P(u−∇J)−u‖∞ ≤ 1e-8·(1+J):");
    for (name, arr) in cases {
        let t = TargetState::from_array(arr);
        print!("  {name:10}");
        for &n in &HORIZONS {
            let _ = solver.solve(&x0, &t, n, WarmStart::Cold, clock).unwrap();
            let mut times = Vec::new();
            let mut last = None;
            for _ in 0..20 {
                let s = solver.solve(&x0, &t, n, WarmStart::Cold, clock).unwrap();
                times.push(s.status.solve_time_s);
                last = Some(s.status);
            }
            let st = last.unwrap();
            let flag = if st.exit == ExitReason::Converged {
                ""
            } else {
                "!"
            };
            let (b, _) = solver.last_passes(n).unwrap();
            print!(
                " | N={n}: {:2} it {:3} bp {:6.3} ms (min {:6.3}){flag}",
                st.iterations,
                b,
                pct(&times, 0.5) * 1e3,
                pct(&times, 0.0) * 1e3
            );
        }
        println!();
    }
}

fn closed_loop(solver: &mut NmpcSolver, clock: &Wall, name: &str, target0: [f64; 5]) {
    let model = solver.model().clone();
    let ts = solver.config().ts_s;
    println!("closed loop '{name}', target starts at {target0:?}, 400 steps:");
    for &n in &HORIZONS {
        let mut x = DdrState::zeros();
        let mut target = target0;
        let (mut warm, mut u) = (vec![0.0; 2 * n], vec![0.0; 2 * n]);
        let (mut times, mut iters, mut dist) = (vec![], vec![], vec![]);
        let mut not_converged = 0;
        let mut passes = (0.0, 0.0);
        for step in 0..400 {
            let t = TargetState::from_array(target);
            let ws = if step == 0 {
                WarmStart::Cold
            } else {
                WarmStart::Sequence(&warm)
            };
            let st = solver.solve_into(&x, &t, n, ws, clock, &mut u).unwrap();
            if step > 0 {
                times.push(st.solve_time_s);
                iters.push(st.iterations as f64);
                let (b, f) = solver.last_passes(n).unwrap();
                passes.0 += b as f64;
                passes.1 += f as f64;
            }
            if st.exit != ExitReason::Converged {
                not_converged += 1;
            }
            x = model.step(&x, &Vector2::new(u[0], u[1]), ts).unwrap();
            let p = exact_motion(
                &Vector3::new(target[0], target[1], target[2]),
                target[3],
                target[4],
                ts,
            );
            target = [p[0], p[1], p[2], target[3], target[4]];
            dist.push((target[0] - x[0]).hypot(target[1] - x[1]));
            shift_warm_start(&u, &mut warm);
        }
        println!(
            "  N={n:3}: warm step p50 {:7.1} µs p90 {:7.1} µs max {:8.1} µs | iterations p50 {} max {} | passes/step {:.2} back {:.2} fwd | not converged {not_converged} | distance at 4 s {:.3} m, at 16 s {:.3} m",
            pct(&times, 0.5) * 1e6,
            pct(&times, 0.9) * 1e6,
            pct(&times, 1.0) * 1e6,
            pct(&iters, 0.5),
            pct(&iters, 1.0),
            passes.0 / 399.0,
            passes.1 / 399.0,
            dist[99],
            dist[399],
        );
    }
}

fn main() {
    let only_loop = std::env::args().any(|a| a == "loop");
    let clock = Wall(Instant::now());
    let mut solver = NmpcSolver::new(DdrModel::thesis(), NmpcConfig::default()).unwrap();
    if !only_loop {
        cold(&mut solver, &clock);
    }
    closed_loop(&mut solver, &clock, "bench arc", [0.4, 0.3, 0.0, 0.2, 0.25]);
    closed_loop(
        &mut solver,
        &clock,
        "circle r=1 m",
        [0.5, 0.3, 0.0, 0.2, 0.2],
    );
}
