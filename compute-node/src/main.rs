//! `compute-node`: the camera and the NMPC pool of one compute node, on Zenoh. The final
//! report (JSON) goes to `--report FILE`, else to the log.

use anyhow::Context;
use atoc_bus::ServiceArgs;
use atoc_compute_node::{ComputeNodeConfig, ComputeNodeOverrides, run};
use clap::Parser;

/// atoc compute node: camera estimates on every clock tick and NMPC solves on request.
#[derive(Debug, Parser)]
#[command(version)]
struct Cli {
    #[command(flatten)]
    service: ServiceArgs,
    #[command(flatten)]
    log: atoc_bus::binary::LogArgs,
    #[command(flatten)]
    overrides: ComputeNodeOverrides,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    atoc_bus::binary::run_main(cli.log, serve(cli))
}

async fn serve(cli: Cli) -> anyhow::Result<()> {
    let cfg = ComputeNodeConfig::resolve(&cli.service, &cli.overrides)?;
    let world = cli.service.resolved_world();
    let report =
        atoc_bus::binary::serve(&cli.service, &world, |bus, stop| run(bus, cfg, stop)).await?;
    let json = serde_json::to_string_pretty(&report).context("serializing the report")?;
    match &cli.overrides.report {
        Some(path) => {
            std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?
        }
        None => tracing::info!(report = %json, "final report"),
    }
    Ok(())
}
