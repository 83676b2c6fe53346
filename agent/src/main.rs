//! `agent`: one robot's controller as a service (see `atoc_agent`). Prints the run's report as
//! JSON on stdout when it stops (Ctrl-C or SIGTERM; a second signal exits at once).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result};
use atoc_agent::{AgentConfig, PlacementMode};
use atoc_bus::{Bus, ZenohArgs};
use atoc_protocol::{Keys, WireFormat};
use clap::Parser;
use tokio::sync::watch;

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

static STOP: AtomicBool = AtomicBool::new(false);

/// Async-signal-safe: one atomic store; a second signal exits at once.
extern "C" fn on_signal(_sig: libc::c_int) {
    if STOP.swap(true, Ordering::SeqCst) {
        // SAFETY: `_exit` is async-signal-safe.
        unsafe { libc::_exit(130) };
    }
}

/// SIGINT and SIGTERM set [`STOP`] (tokio's `signal` feature would rebuild zenoh's stack).
fn install_signal_handlers() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only touches an atomic and calls `_exit`.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

#[tokio::main]
async fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let cfg = load_config(&cli)?;
    let keys = Keys::new(&cli.world).context("world id")?;
    let session = atoc_bus::open(cli.zenoh.to_zenoh_config().context("zenoh config")?)
        .await
        .context("opening the zenoh session")?;
    let bus = Bus::new(session.clone(), keys, cli.format);

    install_signal_handlers();
    let (stop_tx, stop_rx) = watch::channel(false);
    tokio::spawn(async move {
        let mut every = tokio::time::interval(Duration::from_millis(50));
        loop {
            every.tick().await;
            if STOP.load(Ordering::SeqCst) {
                tracing::info!("signal: stopping");
                let _ = stop_tx.send(true);
                return;
            }
        }
    });

    let report = atoc_agent::run(bus, cfg, stop_rx).await.context("agent")?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    session
        .close()
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("closing the zenoh session")?;
    Ok(())
}
