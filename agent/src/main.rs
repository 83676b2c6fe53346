//! `agent`: one robot's controller as a service (see `atoc_agent`). Prints the run's report as
//! JSON on stdout when it stops (Ctrl-C or SIGTERM; a second signal exits at once).

use std::path::PathBuf;

use anyhow::{Context, Result};
use atoc_agent::{AgentConfig, PlacementMode};
use atoc_bus::ZenohArgs;
use atoc_protocol::WireFormat;
use clap::Parser;

#[derive(Debug, Parser)]
#[command(
    name = "agent",
    version,
    about = "atoc agent: observer, delay-compensated NMPC onboard or remote, wheel commands"
)]
struct Cli {
    /// Agent config (TOML; see deploy/config/agent.toml). Defaults without it.
    #[arg(long, env = "ATOC_CONFIG")]
    config: Option<PathBuf>,
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// World id (key prefix atoc/<world>/).
    #[arg(long, env = "ATOC_WORLD", default_value = "default")]
    world: String,
    /// Payload format.
    #[arg(long, env = "ATOC_FORMAT", default_value = "postcard")]
    format: WireFormat,
    /// Robot id (overrides robot).
    #[arg(long)]
    robot: Option<String>,
    /// local | remote | remote_with_fallback (overrides policy.placement).
    #[arg(long)]
    placement: Option<PlacementMode>,
    /// Horizon N (overrides policy.horizon).
    #[arg(long)]
    horizon: Option<usize>,
}

fn load_config(cli: &Cli) -> Result<AgentConfig> {
    let mut cfg = match &cli.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            AgentConfig::from_toml_str(&text)
                .with_context(|| format!("parsing {}", path.display()))?
        }
        None => AgentConfig::default(),
    };
    if let Some(r) = &cli.robot {
        cfg.robot = r.clone();
    }
    if let Some(p) = cli.placement {
        cfg.policy.placement = p;
    }
    if let Some(n) = cli.horizon {
        cfg.policy.horizon = n;
    }
    cfg.validate().context("checking the config")?;
    Ok(cfg)
}

#[tokio::main]
async fn main() -> Result<()> {
    atoc_bus::binary::init_tracing();
    let cli = Cli::parse();
    let cfg = load_config(&cli)?;
    let bus = atoc_bus::binary::open_bus(&cli.zenoh, &cli.world, cli.format)
        .await
        .context("opening the zenoh session")?;
    let stop_rx = atoc_bus::binary::stop_on_signals();

    let report = atoc_agent::run(bus.clone(), cfg, stop_rx)
        .await
        .context("agent")?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    atoc_bus::binary::close_bus(&bus)
        .await
        .context("closing the zenoh session")?;
    Ok(())
}
