//! `world-sim`: the ground-truth service (see `atoc_world_sim::service`). Prints the run's
//! report as JSON on stdout when it ends (scenario end or Ctrl-C).

use anyhow::{Context, Result};
use atoc_bus::ServiceArgs;
use atoc_world_sim::{WorldSimConfig, WorldSimOverrides, service};
use clap::Parser;

#[derive(Debug, Parser)]
#[command(
    name = "world-sim",
    version,
    about = "atoc ground truth: quadrotor, ground robots, encoders, clock"
)]
struct Cli {
    #[command(flatten)]
    service: ServiceArgs,
    #[command(flatten)]
    log: atoc_bus::binary::LogArgs,
    #[command(flatten)]
    overrides: WorldSimOverrides,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    atoc_bus::binary::run_main(cli.log, serve(cli))
}

async fn serve(cli: Cli) -> Result<()> {
    let cfg = WorldSimConfig::resolve(&cli.service, &cli.overrides)?;
    // Before the session: a client waits for its router, and a typo must not wait with it.
    let scenario = atoc_world_sim::scenario::load_scenario(&cfg.world.scenario)
        .with_context(|| format!("scenario {:?}", cfg.world.scenario))?;
    let world = cfg.world.world_id.clone();
    let report = atoc_bus::binary::serve(&cli.service, &world, |bus, stop_rx| {
        service::run_with_scenario(bus, cfg, scenario, stop_rx)
    })
    .await?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
