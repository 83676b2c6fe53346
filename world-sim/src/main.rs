//! `world-sim`: the ground-truth service (see `atoc_world_sim::service`). Prints the run's
//! report as JSON on stdout when it ends (scenario end or Ctrl-C).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use atoc_bus::ZenohArgs;
use atoc_protocol::WireFormat;
use atoc_world_sim::service::{self, ClockMode, ServiceConfig};
use clap::Parser;

#[derive(Debug, Parser)]
#[command(
    name = "world-sim",
    version,
    about = "atoc ground truth: quadrotor, ground robots, encoders, clock"
)]
struct Cli {
    /// Service config (TOML; see deploy/config/world-sim.toml). Defaults without it.
    #[arg(long, env = "ATOC_CONFIG")]
    config: Option<PathBuf>,
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// World id (key prefix atoc/<world>/); default the config's world.world_id.
    #[arg(long, env = "ATOC_WORLD")]
    world: Option<String>,
    /// Payload format.
    #[arg(long, env = "ATOC_FORMAT", default_value = "postcard")]
    format: WireFormat,
    /// Built-in scenario name or scenario TOML file (overrides world.scenario).
    #[arg(long, value_name = "NAME|FILE")]
    scenario: Option<String>,
    /// lockstep | realtime (overrides clock).
    #[arg(long)]
    clock: Option<ClockMode>,
    /// World seed (overrides world.seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Simulated duration in seconds (overrides duration_s).
    #[arg(long)]
    duration_s: Option<f64>,
}

/// A scenario file named in the config is relative to the config's folder.
fn resolve_config_scenario(cfg: &mut ServiceConfig, config_path: &Path) {
    let spec = &cfg.world.scenario;
    if atoc_world_sim::builtin::toml(spec).is_some() || Path::new(spec).is_absolute() {
        return;
    }
    if let Some(dir) = config_path.parent() {
        let candidate = dir.join(spec);
        if candidate.is_file() {
            cfg.world.scenario = candidate.display().to_string();
        }
    }
}

fn load_config(cli: &Cli) -> Result<ServiceConfig> {
    let mut cfg = match &cli.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            let mut cfg = ServiceConfig::from_toml_str(&text)
                .with_context(|| format!("parsing {}", path.display()))?;
            resolve_config_scenario(&mut cfg, path);
            cfg
        }
        None => ServiceConfig::default(),
    };
    if let Some(w) = &cli.world {
        cfg.world.world_id = w.clone();
    }
    if let Some(s) = &cli.scenario {
        cfg.world.scenario = s.clone();
    }
    if let Some(c) = cli.clock {
        cfg.clock = c;
    }
    if let Some(s) = cli.seed {
        cfg.world.seed = s;
    }
    if let Some(d) = cli.duration_s {
        cfg.duration_s = Some(d);
    }
    cfg.timing().context("checking the config")?;
    Ok(cfg)
}

#[tokio::main]
async fn main() -> Result<()> {
    atoc_bus::binary::init_tracing();
    let cli = Cli::parse();
    let cfg = load_config(&cli)?;
    let bus = atoc_bus::binary::open_bus(&cli.zenoh, &cfg.world.world_id, cli.format)
        .await
        .context("opening the zenoh session")?;
    let stop_rx = atoc_bus::binary::stop_on_signals();

    let report = service::run(bus.clone(), cfg, stop_rx)
        .await
        .context("world-sim")?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    atoc_bus::binary::close_bus(&bus)
        .await
        .context("closing the zenoh session")?;
    Ok(())
}
