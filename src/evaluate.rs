//! `atoc evaluate`: the GP allocator against always-N_max and against the oracle, on one
//! scenario, with its figures: regret, solver time saved, tracking.
//!
//! Three chases of the same scenario and seed:
//! 1. `fixed`: always N_max (the largest horizon of the model), onboard;
//! 2. `allocator`: the GP allocator, audited (every horizon also solved each period, so the
//!    oracle's choice and the regret are known; [`atoc_agent::policy`]);
//! 3. `oracle` (with `--oracle`): the oracle's choice applied.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use atoc_agent::{AllocatorApply, AllocatorReport, PlacementMode, PolicyKind};
use atoc_protocol::WireFormat;
use clap::Args;
use serde::Serialize;

use crate::run::{self, ChaseArgs, RunArgs, RunSummary};

#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// Model file from `atoc train`, or `builtin` (the shipped model of the CPU profile).
    #[arg(long, default_value = "builtin")]
    pub model: String,
    #[command(flatten)]
    pub chase: ChaseArgs,
    /// Also run with the oracle's choices applied.
    #[arg(long)]
    pub oracle: bool,
    /// Write the evaluation as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// One chase of the evaluation.
#[derive(Debug, Serialize)]
pub struct Leg {
    pub name: String,
    pub position_error_rms_m: f64,
    pub heading_error_rms_rad: f64,
    pub missed_deadlines: u64,
    /// Σ onboard solve times (× cpu_factor, or modeled) [s].
    pub onboard_solve_s: f64,
    /// Σ node solve times of remote solves [s].
    pub remote_solve_s: f64,
    pub onboard_solves: u64,
    pub remote_solves: u64,
    pub allocator: Option<AllocatorReport>,
    pub wall_time_s: f64,
}

impl Leg {
    fn new(name: &str, s: &RunSummary) -> Self {
        let total = |v: &[atoc_agent::HorizonTimes]| {
            v.iter()
                .map(|t| t.count as f64 * t.mean_ms * 1e-3)
                .sum::<f64>()
        };
        Self {
            name: name.into(),
            position_error_rms_m: s.position_error_rms_m,
            heading_error_rms_rad: s.heading_error_rms_rad,
            missed_deadlines: s.missed_deadlines,
            onboard_solve_s: s.agents.iter().map(|a| total(&a.onboard_solve_ms)).sum(),
            remote_solve_s: s.agents.iter().map(|a| total(&a.remote_solve_ms)).sum(),
            onboard_solves: s.onboard_solves,
            remote_solves: s.remote_solves,
            allocator: s.agents.first().and_then(|a| a.allocator.clone()),
            wall_time_s: s.wall_time_s,
        }
    }

    fn solve_s(&self) -> f64 {
        self.onboard_solve_s + self.remote_solve_s
    }
}

/// The figures, each with its target.
#[derive(Debug, Serialize)]
pub struct Figures {
    /// (J_allocator − J_oracle) / J_oracle over the run (target ≤ [`REGRET_GOAL`]).
    pub regret_fraction: f64,
    /// 1 − solve time(allocator) / solve time(always N_max) (target ≥ 0.5).
    pub solver_time_saved_fraction: f64,
    /// position RMS(allocator) / position RMS(always N_max) (target ≤ 1.1).
    pub tracking_ratio: f64,
    pub regret_ok: bool,
    pub time_saved_ok: bool,
    pub tracking_ok: bool,
}

#[derive(Debug, Serialize)]
pub struct Evaluation {
    pub scenario: String,
    pub horizon_max: u16,
    pub cpu_factor: f64,
    pub timing: String,
    pub legs: Vec<Leg>,
    pub figures: Figures,
}

/// Issue 10's goal for the regret against the oracle (the thesis aimed at 5 %).
const REGRET_GOAL: f64 = 0.25;

pub fn run(args: &EvaluateArgs) -> Result<()> {
    let mut base = run::resolve_config(&RunArgs {
        chase: args.chase.clone(),
        ..RunArgs::default()
    })?;
    base.agent.policy.allocator.model = args.model.clone();
    let model = atoc_agent::policy::load_model(&base.agent)?;
    let n_max = *model
        .meta
        .horizons
        .iter()
        .max()
        .context("model without horizons")?;
    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    let chase = |name: &str, cfg: crate::run::RunConfig| -> Result<Leg> {
        tracing::info!(leg = name, "chase");
        let s = rt
            .block_on(run::run_chase(cfg, WireFormat::Postcard))
            .with_context(|| format!("the {name} chase"))?;
        println!("{name}:\n{}", s.table());
        Ok(Leg::new(name, &s))
    };

    let mut fixed = base.clone();
    fixed.agent.policy.kind = PolicyKind::Fixed;
    fixed.agent.policy.horizon = usize::from(n_max);
    fixed.agent.policy.placement = PlacementMode::Onboard;
    let mut legs = vec![chase("fixed", fixed)?];

    let mut alloc = base.clone();
    alloc.agent.policy.kind = PolicyKind::Allocator;
    alloc.agent.policy.allocator.audit = true;
    alloc.agent.policy.allocator.apply = AllocatorApply::Allocator;
    legs.push(chase("allocator", alloc.clone())?);
    if args.oracle {
        let mut o = alloc;
        o.agent.policy.allocator.apply = AllocatorApply::Oracle;
        legs.push(chase("oracle", o)?);
    }

    let (f, a) = (&legs[0], &legs[1]);
    let Some(audit) = a.allocator.as_ref().and_then(|r| r.audit.as_ref()) else {
        bail!("the allocator chase made no audit");
    };
    let regret = audit.regret_fraction;
    let saved = 1.0 - a.solve_s() / f.solve_s();
    let tracking = a.position_error_rms_m / f.position_error_rms_m;
    let figures = Figures {
        regret_fraction: regret,
        solver_time_saved_fraction: saved,
        tracking_ratio: tracking,
        regret_ok: regret <= REGRET_GOAL,
        time_saved_ok: saved >= 0.5,
        tracking_ok: tracking <= 1.1,
    };
    println!(
        "regret {:.2} % (≤ {:.0} %: {}), solver time saved {:.1} % (≥ 50 %: {}), tracking {:.3}x of always N={n_max} (≤ 1.1: {})",
        regret * 100.0,
        REGRET_GOAL * 100.0,
        figures.regret_ok,
        saved * 100.0,
        figures.time_saved_ok,
        tracking,
        figures.tracking_ok
    );
    let eval = Evaluation {
        scenario: base.world_sim.world.scenario.clone(),
        horizon_max: n_max,
        cpu_factor: base.agent.cpu_factor,
        timing: format!("{:?}", base.agent.timing).to_lowercase(),
        legs,
        figures,
    };
    if let Some(p) = &args.json {
        std::fs::write(p, serde_json::to_string_pretty(&eval)?)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}
