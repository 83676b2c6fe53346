//! `agent`: one robot's controller as a service (see `atoc_agent`). Prints the run's report as
//! JSON on stdout when it stops (SIGINT or SIGTERM).

use atoc_agent::{AgentConfig, AgentOverrides};
use atoc_bus::ServiceArgs;
use clap::Parser;

#[derive(Debug, Parser)]
#[command(
    name = "agent",
    version,
    about = "atoc agent: observer, delay-compensated NMPC onboard or remote, wheel commands"
)]
struct Cli {
    #[command(flatten)]
    service: ServiceArgs,
    #[command(flatten)]
    log: atoc_bus::binary::LogArgs,
    #[command(flatten)]
    overrides: AgentOverrides,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    atoc_bus::binary::run_main(cli.log, serve(cli))
}

async fn serve(cli: Cli) -> anyhow::Result<()> {
    let cfg = AgentConfig::resolve(&cli.service, &cli.overrides)?;
    let world = cli.service.resolved_world();
    let run = |bus, stop| atoc_agent::run(bus, cfg, stop);
    let report = atoc_bus::binary::serve(&cli.service, &world, run).await?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
