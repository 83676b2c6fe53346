//! `atoc calibrate`: fit the allocator's input-term calibration
//! ([`atoc_allocator::calibration`]) on audited runs of the built-in scenarios, and write it
//! into a model file.
//!
//! Each scenario is chased once with the uncalibrated allocator, audited (every horizon
//! solved each period), in lockstep with modeled timing, at a seed kept apart from the ones
//! the figures are evaluated on (101 by default; `atoc evaluate` runs the scenario's own
//! seed). The periods of all scenarios are pooled and the calibration of least regret is
//! searched; the table shows each scenario's regret before and after, replayed on its
//! periods.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use atoc_agent::{AllocatorApply, PolicyKind};
use atoc_allocator::calibration::{CalibrationSet, TIME_FLOOR_QUANTILE, fit};
use atoc_protocol::WireFormat;
use clap::Args;

use crate::run::{self, ChaseArgs, RunArgs};

#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// Model file from `atoc train`, or `builtin` (the shipped model of the CPU profile).
    #[arg(long, default_value = "builtin")]
    pub model: String,
    /// Run configuration (TOML, see deploy/config/system.toml); default: the built-in one.
    #[arg(long, env = "ATOC_CONFIG")]
    pub config: Option<PathBuf>,
    /// The robot's processor: pi4 or slow-sbc (as `atoc evaluate`).
    #[arg(long)]
    pub cpu_profile: Option<atoc_agent::CpuProfile>,
    /// Scenarios to fit on, comma-separated (default: every built-in one).
    #[arg(long, value_delimiter = ',')]
    pub scenarios: Vec<String>,
    /// Seed of the audited runs; keep it apart from the seeds the figures are taken on.
    #[arg(long, default_value_t = 101)]
    pub seed: u64,
    /// Simulated duration of each run [s] (default: the scenario's).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Write the model, with the fitted calibration in `meta.calibration`, to this file.
    #[arg(long)]
    pub write: Option<PathBuf>,
}

pub fn run(args: &CalibrateArgs) -> Result<()> {
    let scenarios: Vec<String> = if args.scenarios.is_empty() {
        atoc_world_sim::scenario::builtin::names()
            .into_iter()
            .map(String::from)
            .collect()
    } else {
        args.scenarios.clone()
    };
    let chase_args = |scenario: &str| ChaseArgs {
        config: args.config.clone(),
        scenario: Some(scenario.to_string()),
        duration_s: args.duration_s,
        seed: Some(args.seed),
        modeled_timing: true,
        cpu_profile: args.cpu_profile,
        link_delay: None,
    };
    let base = run::resolve_config(&RunArgs {
        chase: chase_args(&scenarios[0]),
        ..RunArgs::default()
    })?;
    let mut agent = base.agent.clone();
    agent.policy.allocator.model = args.model.clone();
    let mut model = atoc_agent::policy::load_model(&agent)?;
    let k = model.meta.horizons.len();

    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    let mut per_scenario: Vec<(String, f64, CalibrationSet)> = Vec::new();
    let mut pooled = CalibrationSet::new(k);
    for s in &scenarios {
        let mut cfg = run::resolve_config(&RunArgs {
            chase: chase_args(s),
            ..RunArgs::default()
        })?;
        let a = &mut cfg.agent.policy;
        a.kind = PolicyKind::Allocator;
        a.allocator.model = args.model.clone();
        a.allocator.audit = true;
        a.allocator.apply = AllocatorApply::Allocator;
        a.allocator.calibrated = false;
        tracing::info!(scenario = %s, "audited chase");
        let summary = rt
            .block_on(run::run_chase(cfg, WireFormat::Postcard))
            .with_context(|| format!("the audited chase of {s}"))?;
        let Some(audit) = summary
            .agents
            .first()
            .and_then(|a| a.allocator.as_ref())
            .and_then(|r| r.audit.as_ref())
        else {
            bail!("the chase of {s} made no audit");
        };
        pooled.extend(&audit.calibration)?;
        per_scenario.push((s.clone(), audit.regret_fraction, audit.calibration.clone()));
    }
    let (mut cal, regret) = fit(&pooled)?;
    cal.time_floor_s = pooled.time_floors(TIME_FLOOR_QUANTILE);
    let identity = vec![0.0; k];
    println!(
        "atoc calibrate: {} periods of {} scenarios (seed {}), horizons {:?}",
        pooled.len(),
        scenarios.len(),
        args.seed,
        model.meta.horizons
    );
    println!(
        "  fitted: scale {} , offsets {:?}, time floors {:?} ms ({} % quantile)",
        cal.input_scale,
        cal.input_offset,
        cal.time_floor_s.iter().map(|t| t * 1e3).collect::<Vec<_>>(),
        TIME_FLOOR_QUANTILE * 100.0
    );
    println!(
        "  {:<18} {:>8} {:>12} {:>12} {:>12}",
        "scenario", "periods", "audit", "replay", "calibrated"
    );
    for (s, audited, set) in &per_scenario {
        println!(
            "  {:<18} {:>8} {:>11.1}% {:>11.1}% {:>11.1}%",
            s,
            set.len(),
            audited * 100.0,
            set.regret(1.0, &identity) * 100.0,
            set.regret(cal.input_scale, &cal.input_offset) * 100.0
        );
    }
    println!(
        "  {:<18} {:>8} {:>12} {:>11.1}% {:>11.1}%",
        "pooled",
        pooled.len(),
        "",
        pooled.regret(1.0, &identity) * 100.0,
        regret * 100.0
    );
    cal.fitted_on = format!(
        "atoc calibrate --seed {}{}: {} audited periods of {} ({}), modeled timing; \
         replayed regret {:.1} % -> {:.1} %",
        args.seed,
        args.duration_s
            .map(|d| format!(" --duration-s {d}"))
            .unwrap_or_default(),
        pooled.len(),
        scenarios.join(", "),
        base.agent.cpu_profile.map_or_else(
            || format!("cpu_factor {}", base.agent.cpu_factor),
            |p| p.name().to_string()
        ),
        pooled.regret(1.0, &identity) * 100.0,
        regret * 100.0
    );
    if let Some(p) = &args.write {
        model.meta.calibration = Some(cal);
        std::fs::write(p, model.to_bytes()).with_context(|| format!("writing {}", p.display()))?;
        println!("  wrote {}", p.display());
    }
    Ok(())
}
