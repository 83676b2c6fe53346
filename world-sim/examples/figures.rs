//! Figures quoted in the docs and the report, measured (not asserted):
//! x-step settling under both readings of Table 3.4, 1 kHz vs 10 kHz agreement, the effect of
//! the yaw reference on the ground path, and the wall time of a full thesis run.
//! `cargo run --release -p atoc-world-sim --example figures`
use std::time::Instant;

use atoc_world_sim::scenario::YawSpec;
use atoc_world_sim::*;
use nalgebra::Vector3;

fn fly(q: &Quadrotor, traj: &Trajectory, dt: f64, t_end: f64) -> Vec<QuadState> {
    let r0 = traj.sample(0.0);
    let mut x = QuadState::at_rest(r0.pos, r0.yaw_rad);
    let mut out = vec![x];
    for k in 0..(t_end / dt).round() as usize {
        x = q.step(&x, k as f64 * dt, dt, &|t| traj.sample(t));
        out.push(x);
    }
    out
}

fn main() {
    for (label, gains) in [
        (
            "Table 3.4 as read (K_pa 150, K_da 15)",
            PositionYawGains::thesis(),
        ),
        (
            "Table 3.4 literal (K_pa 15, K_da 150)",
            PositionYawGains::thesis_literal(),
        ),
    ] {
        let q = Quadrotor::new(&QuadrotorConfig {
            gains,
            ..Default::default()
        })
        .unwrap();
        for step in [0.001, 0.05] {
            let r = RefSample::hover(Vector3::new(step, 0.0, 1.0), 0.0);
            let mut x = QuadState::at_rest(Vector3::new(0.0, 0.0, 1.0), 0.0);
            let (dt, mut settle, mut peak) = (1e-3, 0.0, 0.0f64);
            for k in 1..=15_000 {
                x = q.step(&x, (k - 1) as f64 * dt, dt, &|_| r);
                let rel = x.position()[0] / step;
                peak = peak.max(rel);
                if (rel - 1.0).abs() > 0.02 {
                    settle = k as f64 * dt;
                }
            }
            println!(
                "{label}: {step} m x-step, 2 % settling {settle:.3} s, peak {peak:.4} of the step"
            );
        }
    }
    let q = Quadrotor::thesis();
    let sc = Scenario::builtin("thesis").unwrap();
    let a = fly(&q, sc.trajectory(), 1e-3, 30.0);
    let b = fly(&q, sc.trajectory(), 1e-4, 30.0);
    let d = a
        .iter()
        .enumerate()
        .map(|(i, x)| (x.position() - b[10 * i].position()).norm())
        .fold(0.0, f64::max);
    println!("thesis, first 30 s: 1 kHz vs 10 kHz max |Δp| = {d:.2e} m");

    let mut spec = Scenario::builtin("figure_eight").unwrap().spec().clone();
    spec.yaw = YawSpec::Constant { yaw_rad: 0.0 };
    let flat = Scenario::from_spec(spec.clone(), &ActuationLimits::thesis()).unwrap();
    spec.yaw = YawSpec::Spin {
        rate_radps: 0.5,
        ramp_s: 2.0,
        offset_rad: 0.0,
    };
    let spin = Scenario::from_spec(spec, &ActuationLimits::thesis()).unwrap();
    let (a, b) = (
        fly(&q, flat.trajectory(), 1e-3, 60.0),
        fly(&q, spin.trajectory(), 1e-3, 60.0),
    );
    let d = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x.position().xy() - y.position().xy()).norm())
        .fold(0.0, f64::max);
    println!("figure_eight, yaw 0 vs spinning at 0.5 rad/s: max xy difference {d:.2e} m");

    let start = Instant::now();
    let mut w = World::new(WorldConfig::default(), sc.clone()).unwrap();
    w.advance_to((sc.duration_s() * 1e9) as u64).unwrap();
    let el = start.elapsed().as_secs_f64();
    println!(
        "full thesis world ({:.0} s simulated, 1 kHz, one robot): {el:.3} s wall, {:.0}× real time",
        sc.duration_s(),
        sc.duration_s() / el
    );
}
