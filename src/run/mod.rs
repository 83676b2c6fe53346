//! `atoc run`: the whole chase in one process. World-sim, a compute node and one agent per
//! robot share one in-process zenoh session (peer mode, no endpoints, no scouting: nothing
//! leaves the process), lockstep by default, and a summary is printed at the end.

pub mod config;
pub mod summary;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use atoc_bus::{Bus, ZenohArgs};
use atoc_inspect::{Recorder, RecorderReport};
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
    /// arc_spiral, waypoint_dwells, sharp_corners, spinning_yaw) or a scenario TOML file.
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
    /// The robot's processor: pi4 (cpu_factor 5) or slow-sbc (60, where placement matters);
    /// sets cpu_factor, the built-in allocator model and c_ext (docs/allocator.md).
    #[arg(long)]
    pub cpu_profile: Option<atoc_agent::CpuProfile>,
    /// Extra round-trip delay on remote solves, as steps `FROM_S:EXTRA_S[,FROM_S:EXTRA_S…]`
    /// in simulated time (e.g. `0:0,30:0.03`); waited for real with measured timing.
    #[arg(long, value_parser = parse_link_delay)]
    pub link_delay: Option<atoc_agent::LinkDelay>,
}

/// `FROM_S:EXTRA_S[,…]` (see [`ChaseArgs::link_delay`]).
pub fn parse_link_delay(s: &str) -> Result<atoc_agent::LinkDelay, String> {
    let schedule = s
        .split(',')
        .map(|step| {
            let (from, extra) = step
                .split_once(':')
                .ok_or_else(|| format!("{step:?}: expected FROM_S:EXTRA_S"))?;
            let num = |v: &str| {
                v.trim()
                    .parse::<f64>()
                    .map_err(|e| format!("{step:?}: {v:?}: {e}"))
            };
            Ok([num(from)?, num(extra)?])
        })
        .collect::<Result<Vec<_>, String>>()?;
    let l = atoc_agent::LinkDelay { schedule };
    l.validate().map_err(|e| e.to_string())?;
    Ok(l)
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
    /// Record every message of the run into this MCAP file (as `atoc record` does).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Draw the run's figures into this directory (PNG and SVG), as `atoc plot` does from the
    /// run's recording (`--record`'s file, or a temporary one).
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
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
    if let Some(p) = args.chase.cpu_profile {
        cfg = cfg.with_cpu_profile(p);
    }
    if let Some(l) = &args.chase.link_delay {
        cfg.agent.link_delay = l.clone();
    }
    // One process prints its summary at the end: no progress logs.
    cfg.world_sim.progress_every_s = 0.0;
    if let Some(s) = &args.chase.scenario {
        cfg.world_sim.world.scenario = s.clone();
    }
    if args.realtime {
        cfg.world_sim.clock = atoc_protocol::ClockMode::Realtime;
        cfg.agent.clock = atoc_protocol::ClockMode::Realtime;
    }
    // --horizon/--placement run the fixed policy unless --policy says otherwise.
    args.agent.apply(&mut cfg.agent);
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
    Ok(run_chase_recorded(cfg, format, None).await?.0)
}

/// [`run_chase`], recording every message of the world into `record` (MCAP) when given: the
/// recorder subscribes on the run's session before any service starts (it sees tick 0) and
/// holds the publishers back rather than lose a sample.
pub async fn run_chase_recorded(
    cfg: RunConfig,
    format: WireFormat,
    record: Option<&Path>,
) -> anyhow::Result<(RunSummary, Option<RecorderReport>)> {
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
    let recorder = match record {
        Some(path) => Some(
            Recorder::start(
                &session,
                &format!("{}/**", keys.prefix()),
                path,
                keys.world().as_str(),
            )
            .await
            .with_context(|| format!("recording into {}", path.display()))?,
        ),
        None => None,
    };
    let bus = Bus::new(session.clone(), keys, format);
    let (stop_tx, stop_rx) = watch::channel(false);

    let node = tokio::spawn(atoc_compute_node::service::run(
        bus.clone(),
        cfg.compute_node.clone(),
        stop_rx.clone(),
    ));
    // The agents list the live nodes when they start and then every `node_refresh_s` of wall
    // time, which a lockstep run may not last: the node goes first.
    wait_for_node(&bus, cfg.compute_node.node.as_str(), &node).await?;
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
    let recorded = match recorder {
        Some(r) => Some(r.finish().await.context("finishing the recording")?),
        None => None,
    };
    let _ = session.close().await;
    let summary = RunSummary::new(
        &cfg,
        world_report,
        node_report,
        agent_reports,
        wall_s,
        rejected,
    );
    Ok((summary, recorded))
}

/// Longest wait for the in-process compute node's liveliness token.
const NODE_UP_TIMEOUT: Duration = Duration::from_secs(10);

/// Waits until the compute node `id` is live (or has failed, or [`NODE_UP_TIMEOUT`] passed).
async fn wait_for_node<T>(
    bus: &Bus,
    id: &str,
    node: &tokio::task::JoinHandle<T>,
) -> anyhow::Result<()> {
    let started = Instant::now();
    loop {
        let live = bus
            .live(atoc_protocol::Role::ComputeNode, Duration::from_millis(200))
            .await
            .context("listing the compute nodes")?;
        if live.iter().any(|n| n.as_str() == id) {
            return Ok(());
        }
        if node.is_finished() {
            bail!("the compute node stopped before it was up");
        }
        if started.elapsed() > NODE_UP_TIMEOUT {
            bail!("the compute node {id} was not live within {NODE_UP_TIMEOUT:?}");
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let cfg = resolve_config(&args)?;
    let figures = crate::plot_cmd::figure_config(&cfg);
    // --plots goes through a recording, like `atoc plot`: one path from messages to figures.
    let temp =
        (args.plots.is_some() && args.record.is_none()).then(crate::plot_cmd::TempRecording::new);
    let record = args.record.as_deref().or(temp.as_ref().map(|t| t.path()));
    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    let (summary, recorded) = rt.block_on(run_chase_recorded(cfg, args.format, record))?;
    println!("{}", summary.table());
    if let Some(r) = recorded.filter(|_| temp.is_none()) {
        println!(
            "  recorded            {:>10} messages on {} channels to {}",
            r.counts.messages,
            r.counts.channels,
            r.path.display()
        );
    }
    if let Some(p) = &args.summary_json {
        let text = serde_json::to_string_pretty(&summary)?;
        std::fs::write(p, text).with_context(|| format!("writing {}", p.display()))?;
    }
    if let (Some(dir), Some(rec)) = (&args.plots, record) {
        let files = crate::plot_cmd::plot_recording(rec, dir, &figures)?;
        println!(
            "  figures             {:>10} files in {}",
            files.len(),
            dir.display()
        );
    }
    Ok(())
}
