//! `atoc plot FILE.mcap --out DIR`: the figures of a recorded run (thesis Chapter 8) as PNG
//! and SVG. `atoc run --plots DIR` goes through [`plot_recording`] too.

use std::path::{Path, PathBuf};

use anyhow::Context;
use atoc_plot::{ChaseTrace, FigureConfig, WheelBounds};
use clap::Args;

use crate::run::RunConfig;

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// A recording of `atoc record` or `atoc run --record` (MCAP).
    pub file: PathBuf,
    /// Directory for the figures (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// The run's system configuration, for the wheel-speed bounds and the scoring; default:
    /// the built-in one.
    #[arg(long, env = "ATOC_CONFIG")]
    pub config: Option<PathBuf>,
}

/// The bounds of the agents' NMPC and world-sim's scoring, as the run used them.
pub fn figure_config(cfg: &RunConfig) -> FigureConfig {
    FigureConfig {
        wheel_bounds: WheelBounds {
            min_radps: cfg.agent.nmpc.omega_min_radps,
            max_radps: cfg.agent.nmpc.omega_max_radps,
        },
        score: cfg.world_sim.score,
    }
}

/// Reads the recording at `file` and writes its figures into `out`; returns the files.
pub fn plot_recording(file: &Path, out: &Path, cfg: &FigureConfig) -> anyhow::Result<Vec<PathBuf>> {
    let rec = atoc_inspect::recording::read(file)
        .with_context(|| format!("reading the recording {}", file.display()))?;
    let trace = ChaseTrace::from_messages(rec.messages.iter().map(|r| (&r.key, &r.msg)));
    let c = trace.counts;
    if c.mismatched + c.other_world > 0 {
        tracing::warn!(
            mismatched = c.mismatched,
            other_world = c.other_world,
            world = rec.world,
            "messages left out of the figures"
        );
    }
    tracing::info!(
        used = c.used,
        not_plotted = c.not_plotted,
        robots = trace.robots.len(),
        "trace"
    );
    if trace.robots.is_empty() {
        tracing::warn!("the recording has no robot: only the paths figure is drawn");
    }
    atoc_plot::write_run_figures(&trace, cfg, out)
        .with_context(|| format!("writing the figures into {}", out.display()))
}

pub fn run(args: &PlotArgs) -> anyhow::Result<()> {
    let cfg = crate::run::load_config(args.config.as_deref())?;
    for f in plot_recording(&args.file, &args.out, &figure_config(&cfg))? {
        println!("{}", f.display());
    }
    Ok(())
}

/// A recording file in the temporary directory, removed when dropped (on every exit path).
pub struct TempRecording(PathBuf);

impl TempRecording {
    pub fn new() -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let name = format!("atoc-run-{}-{nanos}.mcap", std::process::id());
        Self(std::env::temp_dir().join(name))
    }

    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Default for TempRecording {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for TempRecording {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}
