//! `atoc bench nmpc`: arguments and printing (the bench itself is in [`crate::bench`]).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};

use crate::bench::{self, BenchOptions, Peer, ipopt::IpoptOptions, panoc::PanocOptions};

#[derive(Debug, clap::Subcommand)]
pub enum BenchCmd {
    /// Our NMPC against OpEn (PANOC) and CasADi + IPOPT: cold solves and a warm closed-loop
    /// chase, on the same instances. Run in release.
    Nmpc(NmpcBenchArgs),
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
        let opts = BenchOptions {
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

pub fn run(cmd: &BenchCmd) -> Result<()> {
    match cmd {
        BenchCmd::Nmpc(args) => {
            let opts = args.options()?;
            if cfg!(debug_assertions) {
                tracing::warn!("debug build: run the bench with --release for real figures");
            }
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
            for note in &report.notes {
                eprintln!("note: {note}");
            }
            Ok(())
        }
    }
}
