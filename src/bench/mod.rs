//! `atoc bench nmpc`: our NMPC solver against OpEn's PANOC and CasADi + IPOPT on the same
//! instances, in the same run.
//!
//! Per horizon N, two kinds of job:
//! - `cold`: the first instance of the chase (`instances/arc-start-n100.json` at N = 100)
//!   solved from the thesis's cold start (every input at the upper bound, 8.1), repeated K
//!   times for timing statistics;
//! - `warm`: the steps of a closed-loop chase ([`chase`]) driven by our solver: solve, apply
//!   the first input to the plant, shift the solution one stage, solve again. Each step
//!   becomes a job with its state, target and warm start (our previous solution shifted), and
//!   every peer solves that same job from that same warm start, so all solvers see identical
//!   problems. The first step (a cold solve) is not counted.
//!
//! - `suite` ([`suite`]): seeded random cold instances at one horizon, our single start
//!   against our multi-start, both against an independent solver's best of three starts.
//!
//! Times are wall times around the solve call: ours and PANOC in-process (PANOC's cache
//! allocated once per horizon; building its cost function per job is not timed), IPOPT by
//! `time.perf_counter` around `solver()` in the script (its problem is built once per
//! horizon, not timed). Final costs are all J(u) at the returned, feasible inputs: PANOC's
//! re-evaluated with our cost function, IPOPT's with CasADi's (which the report checks
//! against ours). Not a test: run it in release, `cargo run --release -- bench nmpc`.

pub mod chase;
pub mod ipopt;
pub mod ours;
pub mod panoc;
pub mod remote;
pub mod report;
pub mod suite;

use std::path::PathBuf;

use anyhow::{Result, bail};
use atoc_control::DdrModel;
use atoc_nmpc::NmpcConfig;
use serde::Serialize;
use tracing::{info, warn};

use crate::instance::Problem;
use report::{JobOutcome, Row};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    Cold,
    Warm,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Cold => "cold",
            Mode::Warm => "warm",
        }
    }
}

/// A solver compared in the bench.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    Ours,
    Panoc,
    Ipopt,
}

impl std::str::FromStr for Peer {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "ours" => Ok(Peer::Ours),
            "panoc" => Ok(Peer::Panoc),
            "ipopt" => Ok(Peer::Ipopt),
            other => Err(format!("unknown peer `{other}` (ours, panoc, ipopt)")),
        }
    }
}

/// One problem every solver gets, with our result on it.
#[derive(Debug, Clone)]
pub struct Job {
    pub id: String,
    pub mode: Mode,
    pub repeats: usize,
    /// The instance; `warm_start` is `None` for the cold start.
    pub problem: Problem,
    /// Our final inputs (2N), for the CasADi cost check.
    pub our_inputs: Vec<f64>,
    pub ours: JobOutcome,
}

#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub horizons: Vec<usize>,
    /// Counted warm chase steps per horizon.
    pub steps: usize,
    /// Repeats of each cold solve.
    pub repeats: usize,
    pub peers: Vec<Peer>,
    pub panoc: panoc::PanocOptions,
    pub ipopt: ipopt::IpoptOptions,
    /// The seeded cold-start suite (`None`: not run).
    pub suite: Option<suite::SuiteOptions>,
}

impl BenchOptions {
    pub fn validate(&self) -> Result<()> {
        if self.horizons.is_empty() {
            bail!("--horizons is empty");
        }
        if self.steps == 0 || self.repeats == 0 {
            bail!("--steps and --repeats must be at least 1");
        }
        Ok(())
    }
}

/// The default location of the CasADi peer script (this package's bench/ directory).
pub fn default_casadi_script() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/bench/casadi_nmpc.py"))
}

/// Everything measured, plus notes (skipped peers, ...).
#[derive(Debug, Clone)]
pub struct BenchReport {
    pub rows: Vec<Row>,
    pub suite: Option<suite::SuiteReport>,
    pub notes: Vec<String>,
}

/// Runs the whole bench.
pub fn run(opts: &BenchOptions) -> Result<BenchReport> {
    opts.validate()?;
    let model = DdrModel::thesis();
    let config = NmpcConfig::default();
    let scenario = chase::ChaseScenario::arc();
    let mut jobs: Vec<Job> = Vec::new();
    for &n in &opts.horizons {
        info!(
            horizon = n,
            "ours: cold x{} and {} warm chase steps", opts.repeats, opts.steps
        );
        jobs.extend(ours::run(
            &model,
            &config,
            n,
            &scenario,
            opts.steps,
            opts.repeats,
        )?);
    }

    let mut notes = Vec::new();
    let panoc_out = if opts.peers.contains(&Peer::Panoc) {
        info!("panoc: {} jobs", jobs.len());
        Some(panoc::run(&jobs, &opts.panoc)?)
    } else {
        None
    };
    let ipopt_out = if opts.peers.contains(&Peer::Ipopt) {
        match ipopt::run(&jobs, &opts.ipopt)? {
            ipopt::IpoptRun::Done(out) => Some(out),
            ipopt::IpoptRun::Skipped(why) => {
                warn!("ipopt peer skipped: {why}");
                notes.push(format!("ipopt skipped: {why}"));
                None
            }
        }
    } else {
        None
    };

    let suite = match &opts.suite {
        Some(so) => Some(suite::run(&model, &config, so, &opts.panoc, &opts.ipopt)?),
        None => None,
    };

    let mut rows = Vec::new();
    for &n in &opts.horizons {
        for mode in [Mode::Cold, Mode::Warm] {
            let idx: Vec<usize> = (0..jobs.len())
                .filter(|&i| jobs[i].problem.horizon == n && jobs[i].mode == mode)
                .collect();
            let ours: Vec<JobOutcome> = idx.iter().map(|&i| jobs[i].ours.clone()).collect();
            if opts.peers.contains(&Peer::Ours) {
                rows.push(Row::summarize("ours", n, mode, &ours, None));
            }
            if let Some(p) = &panoc_out {
                let theirs: Vec<JobOutcome> = idx.iter().map(|&i| p[i].clone()).collect();
                rows.push(Row::summarize("panoc", n, mode, &theirs, Some(&ours)));
            }
            if let Some(ip) = &ipopt_out {
                let theirs: Vec<JobOutcome> = idx.iter().map(|&i| ip.outcomes[i].clone()).collect();
                let mut row = Row::summarize("ipopt", n, mode, &theirs, Some(&ours));
                let walls: Vec<f64> = idx
                    .iter()
                    .flat_map(|&i| ip.t_wall_ms[i].iter().copied())
                    .collect();
                row.t_wall_p50_ms = Some(report::percentile(&walls, 0.5));
                row.ours_cost_check_rel_max = Some(
                    idx.iter()
                        .map(|&i| {
                            let o = jobs[i].ours.cost;
                            (ip.ours_cost_casadi[i] - o).abs() / o.abs().max(f64::MIN_POSITIVE)
                        })
                        .fold(0.0, f64::max),
                );
                rows.push(row);
            }
        }
    }
    Ok(BenchReport { rows, suite, notes })
}
