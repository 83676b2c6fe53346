//! `atoc bench nmpc` and `atoc bench remote`: arguments and printing (the benches
//! themselves are in [`crate::bench`]).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};

use atoc_bus::ZenohArgs;

use crate::bench::remote::{self, RemoteBenchOptions};
use crate::bench::{self, BenchOptions, Peer, ipopt::IpoptOptions, panoc::PanocOptions};

#[derive(Debug, clap::Subcommand)]
pub enum BenchCmd {
    /// Our NMPC against OpEn (PANOC) and CasADi + IPOPT: cold solves and a warm closed-loop
    /// chase, on the same instances. Run in release.
    Nmpc(NmpcBenchArgs),
    /// A remote solve's overhead (round trip minus solve time) across processes through a
    /// router, against a bare zenoh get on the same path. Run in release.
    Remote(RemoteBenchArgs),
    /// The empty queryable `bench remote` measures zenoh's floor against (started by it).
    #[command(hide = true)]
    Echo(EchoArgs),
}

#[derive(Debug, clap::Args)]
pub struct RemoteBenchArgs {
    /// Timed requests per row [default: 500; with --quick 30].
    #[arg(long)]
    pub requests: Option<usize>,
    /// Horizons N of the solve rows.
    #[arg(long, value_delimiter = ',', default_value = "10,30,60,100")]
    pub horizons: Vec<usize>,
    /// A short run: fewer requests.
    #[arg(long)]
    pub quick: bool,
    /// One JSON object per row (one a line) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// A zenoh setting for every session of the run (router, node, echo, bench), as
    /// KEY=JSON5; repeatable.
    #[arg(long = "zenoh-set", value_name = "KEY=JSON5")]
    pub zenoh_set: Vec<String>,
    /// Wait for one reply at most this long [ms] (also each request's deadline).
    #[arg(long, default_value_t = 2000)]
    pub timeout_ms: u64,
    /// Every link over mutual TLS (certificates made for the run, removed after it).
    #[arg(long)]
    pub tls: bool,
    /// Idle time before each request [ms]; 0: back to back (the agent asks once a control
    /// period, 40 ms, and pays for cold threads and caches on every hop).
    #[arg(long, default_value_t = 0.0)]
    pub gap_ms: f64,
}

impl RemoteBenchArgs {
    pub fn options(&self) -> Result<RemoteBenchOptions> {
        let requests = self.requests.unwrap_or(if self.quick { 30 } else { 500 });
        let atoc = std::env::current_exe().context("locating the atoc executable")?;
        let bin_dir = atoc
            .parent()
            .context("the atoc executable has no directory")?
            .to_path_buf();
        let opts = RemoteBenchOptions {
            requests,
            warmup: (requests / 10).max(5),
            horizons: self.horizons.clone(),
            zenoh_set: self.zenoh_set.clone(),
            timeout: Duration::from_millis(self.timeout_ms),
            gap: Duration::from_secs_f64(self.gap_ms / 1e3),
            bin_dir,
            atoc,
            tls: self.tls,
        };
        opts.validate()?;
        Ok(opts)
    }
}

#[derive(Debug, clap::Args)]
pub struct EchoArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    #[arg(long, default_value = atoc_protocol::DEFAULT_WORLD)]
    pub world: String,
    /// Stop after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    pub run_for_s: f64,
}

#[derive(Debug, clap::Args)]
pub struct NmpcBenchArgs {
    /// Horizons N to run [default: 10,30,60,100; with --quick 10,30].
    #[arg(long, value_delimiter = ',')]
    pub horizons: Option<Vec<usize>>,
    /// Warm closed-loop chase steps per horizon [default: 250; with --quick 40].
    #[arg(long)]
    pub steps: Option<usize>,
    /// Repeats of each cold solve [default: 20; with --quick 5].
    #[arg(long)]
    pub repeats: Option<usize>,
    /// Solvers to report (ours always runs: its chase makes the instances).
    #[arg(long, value_delimiter = ',', default_value = "ours,panoc,ipopt")]
    pub peers: Vec<Peer>,
    /// A short run: fewer horizons, steps and repeats.
    #[arg(long)]
    pub quick: bool,
    /// One JSON object per line instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also write the JSON lines to this file.
    #[arg(long)]
    pub json_out: Option<PathBuf>,
    /// PANOC exit tolerance on ‖γ·FPR‖.
    #[arg(long, default_value_t = PanocOptions::default().tolerance)]
    pub panoc_tol: f64,
    /// PANOC L-BFGS memory.
    #[arg(long, default_value_t = PanocOptions::default().lbfgs_memory)]
    pub panoc_lbfgs: usize,
    /// PANOC iteration cap.
    #[arg(long, default_value_t = PanocOptions::default().max_iterations)]
    pub panoc_max_iter: usize,
    /// Python interpreter for the CasADi peer.
    #[arg(long, default_value = "python3")]
    pub python: String,
    /// The CasADi peer script [default: bench/casadi_nmpc.py of this package].
    #[arg(long)]
    pub casadi_script: Option<PathBuf>,
    /// Timeout for the CasADi peer run, all jobs together [s].
    #[arg(long, default_value_t = 3600.0)]
    pub peer_timeout_s: f64,
    /// Instances of the seeded cold-start suite [default: 200; with --quick 10]; 0: none.
    #[arg(long)]
    pub suite_count: Option<usize>,
    /// Seed of the cold-start suite.
    #[arg(long, default_value_t = 1)]
    pub suite_seed: u64,
    /// Horizon of the cold-start suite.
    #[arg(long, default_value_t = 100)]
    pub suite_horizon: usize,
    /// Timed solves per suite instance and mode (the median is kept).
    #[arg(long, default_value_t = 5)]
    pub suite_repeats: usize,
    /// The suite's reference solver when no stored reference matches: ipopt (PANOC if
    /// IPOPT cannot run) or panoc.
    #[arg(long, default_value = "ipopt")]
    pub suite_reference: String,
    /// A stored suite reference, used when it is for the same seed, horizon and problem
    /// [default: bench/reference/cold-suite-ipopt.json of this package].
    #[arg(long)]
    pub suite_reference_file: Option<PathBuf>,
    /// Write the suite reference used to this file.
    #[arg(long)]
    pub suite_reference_out: Option<PathBuf>,
}

impl NmpcBenchArgs {
    pub fn options(&self) -> Result<BenchOptions> {
        let (h, s, r) = if self.quick {
            (vec![10, 30], 40, 5)
        } else {
            (vec![10, 30, 60, 100], 250, 20)
        };
        anyhow::ensure!(
            self.peer_timeout_s.is_finite() && self.peer_timeout_s > 0.0,
            "--peer-timeout-s must be positive"
        );
        anyhow::ensure!(
            self.panoc_tol.is_finite() && self.panoc_tol > 0.0 && self.panoc_max_iter > 0,
            "--panoc-tol and --panoc-max-iter must be positive"
        );
        let suite_count = self
            .suite_count
            .unwrap_or(if self.quick { 10 } else { 200 });
        let reference = match self.suite_reference.as_str() {
            "ipopt" => bench::suite::ReferenceSolver::Ipopt,
            "panoc" => bench::suite::ReferenceSolver::Panoc,
            other => anyhow::bail!("--suite-reference {other}: expected ipopt or panoc"),
        };
        anyhow::ensure!(self.suite_repeats > 0, "--suite-repeats must be at least 1");
        let suite = (suite_count > 0).then(|| bench::suite::SuiteOptions {
            count: suite_count,
            seed: self.suite_seed,
            horizon: self.suite_horizon,
            repeats: self.suite_repeats,
            reference,
            stored: Some(
                self.suite_reference_file
                    .clone()
                    .unwrap_or_else(bench::suite::default_reference_file),
            ),
            write: self.suite_reference_out.clone(),
        });
        let opts = BenchOptions {
            suite,
            horizons: self.horizons.clone().unwrap_or(h),
            steps: self.steps.unwrap_or(s),
            repeats: self.repeats.unwrap_or(r),
            peers: self.peers.clone(),
            panoc: PanocOptions {
                tolerance: self.panoc_tol,
                lbfgs_memory: self.panoc_lbfgs,
                max_iterations: self.panoc_max_iter,
            },
            ipopt: IpoptOptions {
                python: self.python.clone(),
                script: self
                    .casadi_script
                    .clone()
                    .unwrap_or_else(bench::default_casadi_script),
                timeout: Duration::from_secs_f64(self.peer_timeout_s),
            },
        };
        opts.validate()?;
        Ok(opts)
    }
}

fn warn_debug_build() {
    if cfg!(debug_assertions) {
        tracing::warn!("debug build: run the bench with --release for real figures");
    }
}

pub fn run(cmd: &BenchCmd) -> Result<()> {
    match cmd {
        BenchCmd::Remote(args) => {
            let opts = args.options()?;
            warn_debug_build();
            let report = remote::run(&opts)?;
            if args.json {
                for row in &report.rows {
                    println!("{}", serde_json::to_string(row)?);
                }
            } else {
                print!("{}", remote::table(&report));
                println!(
                    "µs; {} requests a row; ovh: round trip − the node's solve time; ovh/flr: \
                     overhead p50 over the bare get's p50",
                    report.requests
                );
                println!(
                    "gap before each request: {} ms; ZENOH_RUNTIME: {}; settings: {:?}",
                    report.gap_ms,
                    report.zenoh_runtime.as_deref().unwrap_or("zenoh's default"),
                    report.zenoh_set
                );
            }
            Ok(())
        }
        BenchCmd::Echo(args) => {
            anyhow::ensure!(
                args.run_for_s.is_finite() && args.run_for_s > 0.0,
                "--run-for-s must be positive"
            );
            remote::echo(
                &args.zenoh,
                &args.world,
                Duration::from_secs_f64(args.run_for_s),
            )
        }
        BenchCmd::Nmpc(args) => {
            let opts = args.options()?;
            warn_debug_build();
            let report = bench::run(&opts)?;
            if let Some(path) = &args.json_out {
                let mut text = String::new();
                for row in &report.rows {
                    text.push_str(&serde_json::to_string(row)?);
                    text.push('\n');
                }
                std::fs::write(path, text)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            if args.json {
                for row in &report.rows {
                    println!("{}", serde_json::to_string(row)?);
                }
            } else {
                print!("{}", bench::report::table(&report.rows));
                println!(
                    "x_ours: p50 time over ours; ours<=: jobs where our final cost is no \
                     higher (rel. {:.0e}); dJ: (J_theirs - J_ours)/|J_ours|",
                    bench::report::COST_TIE_REL
                );
                for row in report.rows.iter().filter(|r| r.solver == "ipopt") {
                    println!(
                        "ipopt N={} {}: IPOPT t_wall p50 {:.4} ms; CasADi cost of our \
                         solutions vs ours: max rel. diff {:.1e}",
                        row.horizon,
                        row.mode.as_str(),
                        row.t_wall_p50_ms.unwrap_or(f64::NAN),
                        row.ours_cost_check_rel_max.unwrap_or(f64::NAN)
                    );
                }
            }
            if let Some(suite) = &report.suite {
                if let Some(path) = &args.json_out {
                    let mut text = String::new();
                    for row in &suite.rows {
                        text.push_str(&serde_json::to_string(row)?);
                        text.push('\n');
                    }
                    let mut f = std::fs::OpenOptions::new()
                        .append(true)
                        .open(path)
                        .with_context(|| format!("appending to {}", path.display()))?;
                    std::io::Write::write_all(&mut f, text.as_bytes())?;
                }
                if args.json {
                    for row in &suite.rows {
                        println!("{}", serde_json::to_string(row)?);
                    }
                } else {
                    print!("{}", bench::suite::table(suite));
                }
            }
            for note in &report.notes {
                eprintln!("note: {note}");
            }
            Ok(())
        }
    }
}
