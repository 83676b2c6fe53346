//! The command line: one `Subcommand` variant per command, each in its own module.

use clap::{Parser, Subcommand};

use crate::health_cmd;
use crate::{bench_cmd, evaluate, router_cmd, run, solve_cmd, train};

#[derive(Parser, Debug)]
#[command(name = "atoc", version, about = "Agent-Target Optimized Coordination")]
pub struct Cli {
    /// Log filter (tracing EnvFilter syntax, e.g. `debug` or `atoc=debug`); overrides
    /// RUST_LOG. Default: info.
    #[arg(long, global = true)]
    pub log: Option<String>,
    #[command(subcommand)]
    pub cmd: Cmd,
}

#[derive(Subcommand, Debug)]
pub enum Cmd {
    /// Print the DDR model's RK4 step bound (6.1.10).
    Model,
    /// Solve one NMPC instance file and print the solution as JSON.
    Solve(solve_cmd::SolveArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(bench_cmd::BenchCmd),
    /// The whole chase in one process (embedded Zenoh, lockstep) and its summary.
    Run(run::RunArgs),
    /// A Zenoh router for deployments across processes and hosts.
    Router(router_cmd::RouterArgs),
    /// Exit 0 when a service (role, id) is live on the world, 1 otherwise (healthchecks).
    Health(health_cmd::HealthArgs),
    /// Train the GP allocator: dataset (Algorithms 2, 3), 12 GPs, model file, validation.
    Train(train::TrainArgs),
    /// The GP allocator against always-N_max and the oracle: regret, time saved, tracking.
    Evaluate(evaluate::EvaluateArgs),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.cmd {
        Cmd::Model => {
            let m = atoc_control::DdrModel::thesis();
            println!("max stable RK4 step: {:.5} s", m.max_stable_step_s());
            Ok(())
        }
        Cmd::Solve(args) => solve_cmd::run(&args),
        Cmd::Bench(cmd) => bench_cmd::run(&cmd),
        Cmd::Router(args) => router_cmd::run(args),
        Cmd::Health(args) => health_cmd::run(args),
        Cmd::Run(args) => run::run(args),
        Cmd::Train(args) => train::run(&args),
        Cmd::Evaluate(args) => evaluate::run(&args),
    }
}
