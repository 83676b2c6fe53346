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
    overrides: AgentOverrides,
}

fn main() -> anyhow::Result<()> {
    atoc_bus::binary::block_on_main(serve())
}

async fn serve() -> anyhow::Result<()> {
    atoc_bus::binary::init_tracing(None).map_err(anyhow::Error::msg)?;
    let cli = Cli::parse();
    let cfg = AgentConfig::resolve(&cli.service, &cli.overrides)?;
    let world = cli.service.resolved_world();
    let run = |bus, stop| atoc_agent::run(bus, cfg, stop);
    let report = atoc_bus::binary::serve(&cli.service, &world, run).await?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
