//! The command line: one `Subcommand` variant per command, each in its own module.

use clap::{Parser, Subcommand};

use crate::health_cmd;
use crate::plot_cmd;
use crate::{bench_cmd, calibrate_cmd, certs, evaluate, router_cmd, run, solve_cmd, train};
use crate::{echo_cmd, list_cmd, record_cmd};

#[derive(Parser, Debug)]
#[command(name = "atoc", version, about = "Agent-Target Optimized Coordination")]
pub struct Cli {
    /// Log filter (tracing EnvFilter syntax, e.g. `debug` or `atoc=debug`); overrides
    /// RUST_LOG. Default: info.
    #[arg(long, global = true)]
    pub log: Option<String>,
    #[command(flatten)]
    pub logging: atoc_bus::binary::LogArgs,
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
    /// A CA, one certificate per service and the router's access control (mutual TLS).
    Certs(certs::CertsArgs),
    /// Exit 0 when a service (role, id) is live on the world, 1 otherwise (healthchecks).
    Health(health_cmd::HealthArgs),
    /// Train the GP allocator: dataset (Algorithms 2, 3), 12 GPs, model file, validation.
    Train(train::TrainArgs),
    /// The GP allocator against always-N_max and the oracle: regret, time saved, tracking.
    Evaluate(evaluate::EvaluateArgs),
    /// Fit the allocator's input-term calibration on audited runs and write it into a model.
    Calibrate(calibrate_cmd::CalibrateArgs),
    /// Print every sample of a key expression as one JSON line (decoded, whatever the format).
    Echo(echo_cmd::EchoArgs),
    /// The live services of a world and its keys with their rates.
    List(list_cmd::ListArgs),
    /// Record every sample of a key expression into an MCAP file (opens in Foxglove).
    Record(record_cmd::RecordArgs),
    /// The figures of a recorded run (paths, errors, wheels, horizon, solve times) as PNG and SVG.
    Plot(plot_cmd::PlotArgs),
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
        Cmd::Certs(args) => certs::run(&args),
        Cmd::Run(args) => run::run(args),
        Cmd::Train(args) => train::run(&args),
        Cmd::Evaluate(args) => evaluate::run(&args),
        Cmd::Calibrate(args) => calibrate_cmd::run(&args),
        Cmd::Echo(args) => echo_cmd::run(args),
        Cmd::List(args) => list_cmd::run(args),
        Cmd::Record(args) => record_cmd::run(args),
        Cmd::Plot(args) => plot_cmd::run(&args),
    }
}
