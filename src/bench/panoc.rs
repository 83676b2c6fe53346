//! The OpEn peer: `optimization_engine`'s PANOC (L-BFGS) on the same cost and gradient
//! (`atoc_nmpc::CostFunction`, the functions our solver minimizes) and the same box bounds
//! (`Rectangle`). Its cache is allocated once per horizon and reused; building the cost
//! function of each job (which only copies the state and target) is not timed.

use std::cell::RefCell;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use atoc_nmpc::CostFunction;
use optimization_engine::constraints::Rectangle;
use optimization_engine::panoc::{PANOCCache, PANOCOptimizer};
use optimization_engine::{Problem, SolverError};

use super::Job;
use super::report::JobOutcome;

#[derive(Debug, Clone)]
pub struct PanocOptions {
    /// Exit tolerance on PANOC's fixed-point residual ‖γ·FPR‖.
    pub tolerance: f64,
    pub lbfgs_memory: usize,
    pub max_iterations: usize,
}

impl Default for PanocOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-6,
            lbfgs_memory: 15,
            max_iterations: 20_000,
        }
    }
}

/// Solves every job; outcomes in job order.
pub fn run(jobs: &[Job], opts: &PanocOptions) -> Result<Vec<JobOutcome>> {
    let mut cache: Option<(usize, PANOCCache<f64>)> = None;
    let mut out = Vec::with_capacity(jobs.len());
    for job in jobs {
        let p = &job.problem;
        let n_u = 2 * p.horizon;
        if cache.as_ref().map(|c| c.0) != Some(n_u) {
            cache = Some((n_u, PANOCCache::new(n_u, opts.tolerance, opts.lbfgs_memory)));
        }
        let cache = &mut cache.as_mut().expect("just set").1;
        let lb = vec![p.config.omega_min_radps; n_u];
        let ub = vec![p.config.omega_max_radps; n_u];
        let bounds = Rectangle::new(Some(&lb), Some(&ub));
        let cost = RefCell::new(
            CostFunction::new(&p.model, &p.config, p.horizon, &p.state, &p.target)
                .with_context(|| format!("panoc cost for {}", job.id))?,
        );
        let start: Vec<f64> = p.warm_start.clone().unwrap_or_else(|| ub.clone());
        let mut times = Vec::with_capacity(job.repeats);
        let mut last = None;
        for _ in 0..job.repeats {
            let mut u = start.clone();
            let df = |u: &[f64], g: &mut [f64]| -> Result<(), SolverError> {
                cost.borrow_mut().cost_and_gradient(u, g);
                Ok(())
            };
            let f = |u: &[f64], c: &mut f64| -> Result<(), SolverError> {
                *c = cost.borrow_mut().cost(u);
                Ok(())
            };
            let problem = Problem::new(&bounds, df, f);
            let t0 = Instant::now();
            let status = PANOCOptimizer::new(problem, cache)
                .with_max_iter(opts.max_iterations)
                .solve(&mut u)
                .map_err(|e| anyhow!("panoc on {}: {e}", job.id))?;
            times.push(t0.elapsed().as_secs_f64() * 1e3);
            last = Some((status, u));
        }
        let (status, u) = last.expect("repeats >= 1");
        out.push(JobOutcome {
            times_ms: times,
            iterations: status.iterations() as u32,
            // Re-evaluated with our function, so costs compare exactly.
            cost: cost.borrow_mut().cost(&u),
            converged: status.has_converged(),
        });
    }
    Ok(out)
}
