//! `atoc run`: the whole chase in one process. World-sim, a compute node and one agent per
//! robot share one in-process zenoh session (peer mode, no endpoints, no scouting: nothing
//! leaves the process), lockstep by default, and a summary is printed at the end.

pub mod config;
pub mod summary;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use atoc_bus::{Bus, ZenohArgs};
use atoc_protocol::{Keys, WireFormat};
use clap::Args;
use tokio::sync::watch;

pub use config::{DEFAULT_RUN_TOML, RunConfig};
pub use summary::RunSummary;

/// What every command that runs a chase takes: the configuration, scenario, seed, duration
/// and timing mode (`atoc run`, `atoc evaluate`).
#[derive(Args, Debug, Default, Clone)]
pub struct ChaseArgs {
    /// Run configuration (TOML, see deploy/config/system.toml); default: the built-in one.
    #[arg(long, env = "ATOC_CONFIG")]
    pub config: Option<PathBuf>,
    /// Scenario: a built-in name (thesis, hover_line, figure_eight, random_waypoints,
    /// arc_spiral) or a scenario TOML file.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Simulated duration [s] (default: the scenario's).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Seed of every random draw (world and camera).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Deterministic compute times (modeled from N and iterations) instead of measured ones.
    #[arg(long)]
    pub modeled_timing: bool,
}

#[derive(Args, Debug, Default)]
pub struct RunArgs {
    #[command(flatten)]
    pub chase: ChaseArgs,
    /// Pace the simulation with the wall clock instead of lockstep.
    #[arg(long)]
    pub realtime: bool,
    /// Write the summary as JSON to this file.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Policy: fixed (horizon, placement) or allocator (the GP allocator of 7.2).
    #[arg(long)]
    pub policy: Option<String>,
    /// The allocator's model file (from `atoc train`); implies `--policy allocator`.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Score the allocator against the oracle each period (solves every horizon too).
    #[arg(long)]
    pub audit: bool,
    /// The agent's `--horizon` and `--placement` (onboard, remote, remote_with_fallback).
    #[command(flatten)]
    pub agent: atoc_agent::PolicyOverrides,
    /// Wire format on the in-process bus.
    #[arg(long, default_value = "postcard")]
    pub format: WireFormat,
}

/// The run configuration in `path` (a system file), or the built-in one.
pub fn load_config(path: Option<&std::path::Path>) -> anyhow::Result<RunConfig> {
    let table: toml::Table = atoc_bus::load_toml_or(path, DEFAULT_RUN_TOML)?;
    let shown = path.map_or_else(
        || "<built-in system.toml>".into(),
        |p| p.display().to_string(),
    );
    RunConfig::from_system_table(&table).map_err(|e| anyhow::anyhow!("{shown}: {e}"))
}

/// Merge the command-line overrides into the configuration.
pub fn resolve_config(args: &RunArgs) -> anyhow::Result<RunConfig> {
    let mut cfg = load_config(args.chase.config.as_deref())?;
    // One process prints its summary at the end: no progress logs.
    cfg.world_sim.progress_every_s = 0.0;
    if let Some(s) = &args.chase.scenario {
        cfg.world_sim.world.scenario = s.clone();
    }
    if args.realtime {
        cfg.world_sim.clock = atoc_protocol::ClockMode::Realtime;
        cfg.agent.clock = atoc_protocol::ClockMode::Realtime;
    }
    if let Some(p) = &args.policy {
        cfg.agent.policy.kind = serde_json::from_value(serde_json::Value::String(p.clone()))
            .with_context(|| format!("policy {p:?}: expected fixed or allocator"))?;
    }
    if let Some(m) = &args.model {
        cfg.agent.policy.kind = atoc_agent::PolicyKind::Allocator;
        cfg.agent.policy.allocator.model = m.display().to_string();
    }
    if args.audit {
        cfg.agent.policy.allocator.audit = true;
    }
    args.agent.apply(&mut cfg.agent);
    if let Some(d) = args.chase.duration_s {
        cfg.world_sim.duration_s = Some(d);
    }
    if let Some(seed) = args.chase.seed {
        cfg.world_sim.world.seed = seed;
        cfg.compute_node.seed = seed;
    }
    if args.chase.modeled_timing {
        cfg.agent.timing = atoc_agent::config::TimingMode::Modeled;
    }
    Ok(cfg)
}

/// Run the chase described by `cfg` to its end and return the summary.
pub async fn run_chase(cfg: RunConfig, format: WireFormat) -> anyhow::Result<RunSummary> {
    let cfg = cfg.with_one_problem();
    // Built before anything runs, so a bad model file fails the run at once.
    let mut policies = Vec::new();
    for a in cfg.agents() {
        let policy = atoc_agent::policy::from_config(&a)
            .with_context(|| format!("agent {}: its policy", a.robot))?;
        policies.push((a, policy));
    }
    let session = atoc_bus::open(
        ZenohArgs::in_process()
            .to_zenoh_config()
            .context("in-process zenoh configuration")?,
    )
    .await
    .context("opening the in-process zenoh session")?;
    let keys = Keys::new(&cfg.world_sim.world.world_id).context("world id")?;
    let bus = Bus::new(session.clone(), keys, format);
    let (stop_tx, stop_rx) = watch::channel(false);

    let node = tokio::spawn(atoc_compute_node::service::run(
        bus.clone(),
        cfg.compute_node.clone(),
        stop_rx.clone(),
    ));
    let mut agents = Vec::new();
    for (a, policy) in policies {
        agents.push(tokio::spawn(atoc_agent::run_with_policy(
            bus.clone(),
            a,
            policy,
            stop_rx.clone(),
        )));
    }
    let started = Instant::now();
    let world_report =
        atoc_world_sim::service::run(bus.clone(), cfg.world_sim.clone(), stop_rx.clone())
            .await
            .context("world-sim")?;
    let wall_s = started.elapsed().as_secs_f64();
    // The world does not wait for the last tick's commands: let the agents serve it, then
    // stop the services.
    tokio::time::sleep(Duration::from_millis(50)).await;
    let _ = stop_tx.send(true);
    let limit = Duration::from_secs_f64(cfg.shutdown_timeout_s);
    let node_report = match tokio::time::timeout(limit, node).await {
        Ok(joined) => joined
            .context("compute-node task")?
            .context("compute-node")?,
        Err(_) => bail!("compute-node did not stop within {limit:?}"),
    };
    let mut agent_reports = Vec::new();
    for a in agents {
        match tokio::time::timeout(limit, a).await {
            Ok(joined) => agent_reports.push(joined.context("agent task")?.context("agent")?),
            Err(_) => bail!("an agent did not stop within {limit:?}"),
        }
    }
    let rejected = bus.stats().rejected();
    let _ = session.close().await;
    Ok(RunSummary::new(
        &cfg,
        world_report,
        node_report,
        agent_reports,
        wall_s,
        rejected,
    ))
}

pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let cfg = resolve_config(&args)?;
    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    let summary = rt.block_on(run_chase(cfg, args.format))?;
    println!("{}", summary.table());
    if let Some(p) = &args.summary_json {
        let text = serde_json::to_string_pretty(&summary)?;
        std::fs::write(p, text).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}
