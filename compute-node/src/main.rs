//! `compute-node`: the camera and the NMPC pool of one compute node, on Zenoh.

use std::path::PathBuf;

use anyhow::Context;
use atoc_bus::{Bus, ZenohArgs};
use atoc_compute_node::{ServiceConfig, run};
use atoc_protocol::{Id, Keys, WireFormat};
use clap::{Parser, ValueEnum};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Format {
    Postcard,
    Json,
}

impl From<Format> for WireFormat {
    fn from(f: Format) -> Self {
        match f {
            Format::Postcard => WireFormat::Postcard,
            Format::Json => WireFormat::Json,
        }
    }
}

/// atoc compute node: camera estimates on every clock tick and NMPC solves on request.
#[derive(Debug, Parser)]
#[command(version)]
struct Cli {
    /// The service configuration (TOML); defaults for every omitted field.
    #[arg(long, env = "ATOC_CONFIG")]
    config: Option<PathBuf>,
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// World: every key is under `atoc/<world>/`.
    #[arg(long, env = "ATOC_WORLD", default_value = "default")]
    world: String,
    /// Payload format of what this node publishes (it reads both).
    #[arg(long, env = "ATOC_FORMAT", value_enum, default_value = "postcard")]
    format: Format,
    /// Node id (overrides the configuration's `node`).
    #[arg(long, env = "ATOC_NODE")]
    node: Option<String>,
    /// Solver threads (overrides the configuration; default one per core).
    #[arg(long)]
    workers: Option<usize>,
    /// Do not run the camera (a pure solver node).
    #[arg(long)]
    no_camera: bool,
    /// Write the final report (JSON) to this file; otherwise it is logged.
    #[arg(long)]
    report: Option<PathBuf>,
}

fn load_config(cli: &Cli) -> anyhow::Result<ServiceConfig> {
    let mut cfg = match &cli.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            ServiceConfig::from_toml_str(&text)
                .with_context(|| format!("parsing {}", path.display()))?
        }
        None => ServiceConfig::default(),
    };
    if let Some(node) = &cli.node {
        cfg.node = Id::new(node.clone()).context("--node")?;
    }
    if let Some(w) = cli.workers {
        cfg.workers = Some(w);
    }
    if cli.no_camera {
        cfg.enable_camera = false;
    }
    cfg.validate().context("configuration")?;
    Ok(cfg)
}

fn main() -> anyhow::Result<()> {
    atoc_bus::binary::init_tracing();
    let cli = Cli::parse();
    let cfg = load_config(&cli)?;
    let keys = Keys::new(&cli.world).context("--world")?;
    let zcfg = cli.zenoh.to_zenoh_config().context("zenoh configuration")?;
    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    let report = rt.block_on(async {
        let session = atoc_bus::open(zcfg)
            .await
            .context("opening the zenoh session")?;
        let bus = Bus::new(session.clone(), keys, cli.format.into());
        let stop_rx = atoc_bus::binary::stop_on_signals();
        let report = run(bus, cfg, stop_rx).await.context("compute node")?;
        session
            .close()
            .await
            .map_err(anyhow::Error::from_boxed)
            .context("closing the zenoh session")?;
        anyhow::Ok(report)
    })?;
    let json = serde_json::to_string_pretty(&report).context("serializing the report")?;
    match &cli.report {
        Some(path) => {
            std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?
        }
        None => tracing::info!(report = %json, "final report"),
    }
    Ok(())
}
