//! `atoc solve --instance FILE.json`: solve one instance and print the solution as JSON.

use std::path::PathBuf;

use anyhow::{Context, Result};
use atoc_bus::MonotonicClock;
use atoc_nmpc::{ExitReason, NmpcSolver, Solution, WarmStart};
use serde::Serialize;

use crate::instance::{Instance, Problem};

#[derive(Debug, clap::Args)]
pub struct SolveArgs {
    /// Instance file (docs/instance-format.md); `-` reads standard input.
    #[arg(long)]
    pub instance: PathBuf,
    /// Pretty-print the JSON.
    #[arg(long)]
    pub pretty: bool,
    /// Print the instance with every parameter written out (the form
    /// bench/casadi_nmpc.py reads) instead of solving it.
    #[arg(long)]
    pub resolved: bool,
}

/// What `atoc solve` prints.
#[derive(Debug, Serialize)]
pub struct SolveOutput {
    pub horizon: usize,
    pub ts_s: f64,
    /// 2N inputs `[ω_dr(0), ω_dl(0), ω_dr(1), ...]` [rad/s].
    pub inputs: Vec<f64>,
    /// The input applied now (6.3.1): `[ω_dr(0), ω_dl(0)]`.
    pub first_input: [f64; 2],
    /// J(u) of 6.3.6 at `inputs`.
    pub cost: f64,
    pub status: StatusOutput,
}

#[derive(Debug, Serialize)]
pub struct StatusOutput {
    /// `converged`, `max_iterations`, `time_budget` or `no_progress`.
    pub exit: String,
    pub converged: bool,
    pub iterations: u32,
    pub projected_gradient_inf: f64,
    pub solve_time_s: f64,
    /// Input bounds the solution satisfies [rad/s].
    pub omega_min_radps: f64,
    pub omega_max_radps: f64,
}

/// `MaxIterations` → `max_iterations`.
fn snake_case(name: &str) -> String {
    let mut s = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            s.push('_');
        }
        s.extend(c.to_lowercase());
    }
    s
}

pub fn solve(problem: &Problem) -> Result<Solution> {
    let mut solver =
        NmpcSolver::new(problem.model.clone(), problem.config).context("bad NMPC setup")?;
    let warm = match &problem.warm_start {
        Some(w) => WarmStart::Sequence(w),
        None => WarmStart::Cold,
    };
    solver
        .solve(
            &problem.state,
            &problem.target,
            problem.horizon,
            warm,
            &MonotonicClock::new(),
        )
        .context("solving the instance")
}

pub fn output(problem: &Problem, sol: Solution) -> SolveOutput {
    let st = &sol.status;
    let exit_name = format!("{:?}", st.exit);
    SolveOutput {
        horizon: problem.horizon,
        ts_s: problem.config.ts_s,
        first_input: [sol.inputs[0], sol.inputs[1]],
        cost: st.cost,
        status: StatusOutput {
            exit: snake_case(exit_name.split(['(', ' ', '{']).next().unwrap_or("")),
            converged: matches!(st.exit, ExitReason::Converged),
            iterations: st.iterations,
            projected_gradient_inf: st.projected_gradient_inf,
            solve_time_s: st.solve_time_s,
            omega_min_radps: problem.config.omega_min_radps,
            omega_max_radps: problem.config.omega_max_radps,
        },
        inputs: sol.inputs,
    }
}

fn to_json<T: Serialize>(value: &T, pretty: bool) -> Result<String> {
    Ok(if pretty {
        serde_json::to_string_pretty(value)?
    } else {
        serde_json::to_string(value)?
    })
}

pub fn run(args: &SolveArgs) -> Result<()> {
    let instance = Instance::read(&args.instance)?;
    let problem = instance
        .resolve()
        .with_context(|| format!("invalid instance {}", args.instance.display()))?;
    let text = if args.resolved {
        to_json(&problem.to_resolved_instance()?, args.pretty)?
    } else {
        to_json(&output(&problem, solve(&problem)?), args.pretty)?
    };
    println!("{text}");
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn snake_case_names() {
        assert_eq!(super::snake_case("MaxIterations"), "max_iterations");
        assert_eq!(super::snake_case("Converged"), "converged");
    }
}
