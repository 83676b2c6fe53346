//! Our solver on the bench's jobs: the cold solve repeated, then the warm closed-loop chase
//! whose steps become the jobs every peer solves.

use std::time::Instant;

use anyhow::{Context, Result};
use atoc_bus::MonotonicClock;
use atoc_control::DdrModel;
use atoc_nmpc::{ExitReason, NmpcConfig, NmpcSolver, SolveStatus, WarmStart, shift_warm_start};
use tracing::{debug, info};

use super::chase::{Chase, ChaseScenario};
use super::report::JobOutcome;
use super::{Job, Mode};
use crate::instance::Problem;

fn outcome(times_ms: Vec<f64>, st: &SolveStatus) -> JobOutcome {
    JobOutcome {
        times_ms,
        iterations: st.iterations,
        cost: st.cost,
        converged: matches!(st.exit, ExitReason::Converged),
    }
}

/// The jobs of one horizon: one cold job (timed `repeats` times) and `steps` warm steps.
pub fn run(
    model: &DdrModel,
    config: &NmpcConfig,
    horizon: usize,
    scenario: &ChaseScenario,
    steps: usize,
    repeats: usize,
) -> Result<Vec<Job>> {
    let mut solver = NmpcSolver::new(model.clone(), *config).context("building our solver")?;
    let clock = MonotonicClock::new();
    let mut chase = Chase::new(model.clone(), config.ts_s, scenario);
    let problem = |chase: &Chase, warm: Option<Vec<f64>>| Problem {
        horizon,
        model: model.clone(),
        config: *config,
        state: *chase.agent(),
        target: chase.target(),
        warm_start: warm,
    };
    let mut jobs = Vec::with_capacity(steps + 1);

    // Solutions go into preallocated buffers (`solve_into`): the timed call allocates
    // nothing after the first solve at a horizon.
    let mut u = vec![0.0; 2 * horizon];
    let mut times = Vec::with_capacity(repeats);
    let mut cold = None;
    for _ in 0..repeats {
        let t0 = Instant::now();
        let st = solver
            .solve_into(
                chase.agent(),
                &chase.target(),
                horizon,
                WarmStart::Cold,
                &clock,
                &mut u,
            )
            .with_context(|| format!("our cold solve, N = {horizon}"))?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        cold = Some(st);
    }
    let cold = cold.expect("repeats >= 1");
    jobs.push(Job {
        id: format!("cold-N{horizon}"),
        mode: Mode::Cold,
        repeats,
        problem: problem(&chase, None),
        our_inputs: u.clone(),
        ours: outcome(times, &cold),
    });

    let mut warm = vec![0.0; 2 * horizon];
    let mut dist_sum = 0.0;
    chase.advance([u[0], u[1]])?;
    for step in 1..=steps {
        shift_warm_start(&u, &mut warm);
        let t0 = Instant::now();
        let st = solver
            .solve_into(
                chase.agent(),
                &chase.target(),
                horizon,
                WarmStart::Sequence(&warm),
                &clock,
                &mut u,
            )
            .with_context(|| format!("our warm solve, N = {horizon}, step {step}"))?;
        let dt_ms = t0.elapsed().as_secs_f64() * 1e3;
        jobs.push(Job {
            id: format!("warm-N{horizon}-s{step}"),
            mode: Mode::Warm,
            repeats: 1,
            problem: problem(&chase, Some(warm.clone())),
            our_inputs: u.clone(),
            ours: outcome(vec![dt_ms], &st),
        });
        chase.advance([u[0], u[1]])?;
        dist_sum += chase.distance_m();
        debug!(
            horizon,
            step,
            u0 = ?[u[0], u[1]],
            iterations = st.iterations,
            cost = st.cost,
            distance_m = chase.distance_m(),
            "chase step"
        );
    }
    info!(
        horizon,
        mean_distance_m = dist_sum / steps as f64,
        final_distance_m = chase.distance_m(),
        "chase done"
    );
    Ok(jobs)
}
