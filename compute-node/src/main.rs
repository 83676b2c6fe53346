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
    overrides: ComputeNodeOverrides,
}

fn main() -> anyhow::Result<()> {
    atoc_bus::binary::block_on_main(serve())
}

async fn serve() -> anyhow::Result<()> {
    atoc_bus::binary::init_tracing(None).map_err(anyhow::Error::msg)?;
    let cli = Cli::parse();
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
