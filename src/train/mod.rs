//! `atoc train`: the allocator's dataset (Algorithms 2 and 3), its 12 GPs, the model file the
//! agent loads and a validation report (Tables 7.3/7.4, Figs. 7.7–7.10).
//!
//! Outputs, in `--out` (default `atoc-train/`): `dataset.csv` (reused when its metadata
//! matches the configuration), `allocator-model.json`, `validation.json`, `validation.md` and
//! `validation_N<n>.png` / `.svg`.

pub mod config;

use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use atoc_allocator::csv;
use atoc_allocator::dataset::{DATASET_VERSION, Dataset, DatasetMeta, Split};
use atoc_allocator::features::FeatureSet;
use atoc_allocator::fit::{FitSummary, fit_bank};
use atoc_allocator::generate::{GenerateContext, generate};
use atoc_allocator::model_file::{AllocatorModel, InputTargets, ModelMeta};
use atoc_allocator::validation::{ValidationReport, ValidationRow, validate_bank};
use atoc_bus::MonotonicClock;
use atoc_gp::{GpKey, GpOutput};
use atoc_nmpc::TargetState;
use atoc_plot::{Panel, write_scatter};
use clap::Args;
use serde::Serialize;

use crate::run::RunConfig;
pub use config::{DEFAULT_TRAIN_TOML, TrainConfig};

#[derive(Args, Debug, Default)]
pub struct TrainArgs {
    /// Training configuration (TOML, see deploy/config/train.toml); default: the built-in one.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Run configuration whose `[agent]` the model is trained for (NMPC, robot, CPU factor);
    /// default: the built-in one of `atoc run`.
    #[arg(long)]
    pub run_config: Option<PathBuf>,
    /// A tenth of the thesis's samples and smaller GPs: a first model in well under a minute.
    #[arg(long)]
    pub quick: bool,
    /// Output directory.
    #[arg(long, default_value = "atoc-train")]
    pub out: PathBuf,
    /// Generate a new dataset even when the one in `--out` matches.
    #[arg(long)]
    pub regenerate: bool,
    /// Seed of the dataset (overrides the config).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Samples per horizon (overrides the config and --quick).
    #[arg(long)]
    pub samples: Option<u32>,
    /// The GPs' inputs, `thesis`, `body_frame` or `body_frame_full` (overrides the config).
    #[arg(long, value_parser = parse_feature_set)]
    pub features: Option<FeatureSet>,
    /// Train for this onboard processor (pi4, slow-sbc): its cpu_factor (overrides the run
    /// config's).
    #[arg(long)]
    pub cpu_profile: Option<atoc_agent::CpuProfile>,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

fn parse_feature_set(s: &str) -> Result<FeatureSet, String> {
    serde_json::from_value(serde_json::Value::String(s.into()))
        .map_err(|_| format!("{s:?}: expected thesis, body_frame or body_frame_full"))
}

/// What `validation.json` holds.
#[derive(Debug, Serialize)]
pub struct TrainReport {
    pub dataset: PathBuf,
    pub dataset_reused: bool,
    pub generation_wall_s: Option<f64>,
    pub n_train: usize,
    pub n_validation: usize,
    pub features: FeatureSet,
    pub fit_wall_s: f64,
    /// Median wall time of one period's 12 (or len(bank)) predictive means [µs].
    pub predict_means_us: f64,
    pub models: Vec<(GpKey, FitSummary)>,
    /// Tables 7.3 (MSE) and 7.4 (RMSE): ω_dr, ω_dl [rad/s], T [s].
    pub validation: Vec<ValidationRow>,
    pub model_file: PathBuf,
}

fn workers(cfg: &TrainConfig) -> usize {
    if cfg.workers > 0 {
        cfg.workers
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    }
}

/// Algorithm 3's targets: each scenario's ground projection (3.2.10) every control period.
fn trajectories(cfg: &TrainConfig, ts_s: f64, min_speed_mps: f64) -> Result<Vec<TargetState>> {
    let mut out = Vec::new();
    for name in &cfg.scenarios {
        let sc = atoc_world_sim::scenario::load_scenario(name)
            .with_context(|| format!("scenario {name:?}"))?;
        let traj = sc.trajectory();
        let steps = (traj.end_s() / ts_s).floor() as usize;
        let mut heading = 0.0_f64;
        for k in 0..=steps {
            let g = traj.ground(k as f64 * ts_s);
            let v = g.v.norm();
            // Below the hold speed the heading of motion is undefined: keep the last one (3.2.13).
            let omega = if v >= min_speed_mps {
                heading = g.v[1].atan2(g.v[0]);
                (g.v[0] * g.a[1] - g.v[1] * g.a[0]) / (v * v)
            } else {
                0.0
            };
            out.push(TargetState {
                x_m: g.p[0],
                y_m: g.p[1],
                theta_rad: heading,
                v_mps: v,
                omega_radps: omega,
            });
        }
    }
    Ok(out)
}

fn progress_bar(total: u64, hidden: bool) -> indicatif::ProgressBar {
    if hidden {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} solves (eta {eta})",
        )
        .expect("static template"),
    );
    bar.set_message("generating");
    bar
}

/// The dataset: the one in `path` when it was made with `meta`, else a new one.
fn dataset(
    path: &Path,
    cfg: &TrainConfig,
    run: &RunConfig,
    args: &TrainArgs,
) -> Result<(Dataset, bool, Option<f64>)> {
    let agent = &run.agent;
    let wanted = DatasetMeta {
        version: DATASET_VERSION,
        generator: cfg.generator.clone(),
        nmpc: agent.nmpc,
        ddr: agent.ddr,
        cpu_factor: agent.cpu_factor,
        notes: String::new(),
    };
    if !args.regenerate && path.is_file() {
        let open = || {
            std::fs::File::open(path)
                .map(BufReader::new)
                .with_context(|| format!("opening {}", path.display()))
        };
        // The metadata line decides; the samples are parsed only when they will be used.
        let same = csv::read_csv_meta(open()?).map(|meta| {
            DatasetMeta {
                notes: String::new(),
                ..meta
            } == wanted
        });
        match same {
            Ok(true) => match csv::read_csv(open()?) {
                Ok(ds) => {
                    tracing::info!(path = %path.display(), samples = ds.samples.len(), "reusing the dataset");
                    return Ok((ds, true, None));
                }
                Err(e) => tracing::warn!(error = %e, "unreadable dataset in --out: regenerating"),
            },
            Ok(false) => {
                tracing::info!("the dataset in --out was made with other settings: regenerating")
            }
            Err(e) => tracing::warn!(error = %e, "unreadable dataset in --out: regenerating"),
        }
    }
    let targets = trajectories(cfg, agent.ts_s, run.world_sim.score.heading_min_speed_mps)?;
    let clock = MonotonicClock::new();
    let bar = progress_bar(cfg.generator.total_solves(), args.no_progress);
    let progress = |n: u64| bar.inc(n);
    let ctx = GenerateContext {
        ddr: agent.ddr,
        nmpc: agent.nmpc,
        cpu_factor: agent.cpu_factor,
        clock: &clock,
        trajectory: &targets,
        workers: workers(cfg),
        progress: &progress,
    };
    let started = Instant::now();
    let mut ds = generate(&cfg.generator, &ctx).context("generating the dataset")?;
    let wall_s = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    ds.meta.notes = format!(
        "atoc {} train; Algorithm 3 scenarios: {}; solve times measured on this machine x cpu_factor",
        env!("CARGO_PKG_VERSION"),
        cfg.scenarios.join(", ")
    );
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = BufWriter::new(file);
    csv::write_csv(&ds, &mut w).context("writing the dataset")?;
    w.flush().context("writing the dataset")?;
    tracing::info!(path = %path.display(), samples = ds.samples.len(), wall_s, "dataset written");
    Ok((ds, false, Some(wall_s)))
}

fn output_label(o: GpOutput) -> (&'static str, &'static str) {
    match o {
        GpOutput::WheelSpeedRight => ("ω_dr", "rad/s"),
        GpOutput::WheelSpeedLeft => ("ω_dl", "rad/s"),
        GpOutput::SolveTime => ("T", "s"),
    }
}

pub fn run(args: &TrainArgs) -> Result<()> {
    let mut cfg: TrainConfig = atoc_bus::load_toml_or(args.config.as_deref(), DEFAULT_TRAIN_TOML)?;
    if args.quick {
        cfg = cfg.quick();
    }
    if let Some(s) = args.seed {
        cfg.generator.seed = s;
    }
    if let Some(f) = args.features {
        cfg.features = f;
    }
    if let Some(n) = args.samples {
        cfg.generator.samples_per_horizon = n;
    }
    cfg.generator.validate().context("[generator]")?;
    let mut run_cfg = crate::run::load_config(args.run_config.as_deref())?;
    if let Some(p) = args.cpu_profile {
        run_cfg = run_cfg.with_cpu_profile(p);
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let data_path = args.out.join("dataset.csv");
    let (ds, reused, generation_wall_s) = dataset(&data_path, &cfg, &run_cfg, args)?;

    // The GPs learn (and are validated on) the targets the model predicts.
    let ds = match cfg.input_targets {
        InputTargets::Absolute => ds,
        InputTargets::Difference => ds.with_difference_targets(),
        InputTargets::SquaredDifference => ds.with_squared_difference_targets(),
    };
    let clock = MonotonicClock::new();
    let started = Instant::now();
    let fitted =
        fit_bank(&ds, cfg.features, &cfg.gp, workers(&cfg), &clock).context("fitting the GPs")?;
    let fit_wall_s = started.elapsed().as_secs_f64();
    let horizons = ds.horizons();
    let mut meta = ModelMeta::for_dataset(&ds, cfg.features, ds.meta.notes.clone());
    meta.input_targets = cfg.input_targets;
    meta.train_config = Some(serde_json::to_value(&cfg).context("the training configuration")?);
    let (n_train, n_validation) = (meta.n_train, meta.n_validation);
    let model = AllocatorModel::new(meta, fitted.bank.clone()).context("assembling the model")?;
    let model_path = args.out.join("allocator-model.json");
    std::fs::write(&model_path, model.to_bytes())
        .with_context(|| format!("writing {}", model_path.display()))?;

    let val =
        validate_bank(&model.bank, &ds, cfg.features, Split::Validation).context("validation")?;
    let predict_means_us = time_predictions(&model, &ds)?;
    for h in &horizons {
        write_plot(&args.out, *h, &val)?;
    }
    let tables = val.markdown_tables();
    let report = TrainReport {
        dataset: data_path,
        dataset_reused: reused,
        generation_wall_s,
        n_train,
        n_validation,
        features: cfg.features,
        fit_wall_s,
        predict_means_us,
        models: fitted.per_model.clone(),
        validation: val.rows.clone(),
        model_file: model_path.clone(),
    };
    std::fs::write(
        args.out.join("validation.json"),
        serde_json::to_string_pretty(&report)?,
    )
    .context("writing validation.json")?;
    let md = format!(
        "# Allocator GP validation\n\n{n_train} training and {n_validation} validation samples \
         ({} horizons); {} GPs fitted in {fit_wall_s:.1} s; one period's predictive means in \
         {predict_means_us:.1} µs (median).\n\n{tables}\n",
        horizons.len(),
        model.bank.len()
    );
    std::fs::write(args.out.join("validation.md"), &md).context("writing validation.md")?;
    println!("{md}");
    println!("model: {}", model_path.display());
    if n_validation == 0 {
        bail!("no validation samples: raise samples or validation_fraction");
    }
    Ok(())
}

/// `validation_N<h>.png` and `.svg`: predicted against true for the three outputs
/// (Figs. 7.7–7.10).
fn write_plot(dir: &Path, h: u16, val: &ValidationReport) -> Result<()> {
    let titles: Vec<(String, &str, GpOutput)> = GpOutput::ALL
        .iter()
        .map(|&o| {
            let (name, unit) = output_label(o);
            (format!("{name} (N = {h})"), unit, o)
        })
        .collect();
    let panels: Vec<Panel<'_>> = titles
        .iter()
        .filter_map(|(title, unit, o)| {
            let key = GpKey {
                horizon: u32::from(h),
                output: *o,
            };
            Some(Panel {
                title,
                unit,
                points: val.points_of(key)?,
            })
        })
        .collect();
    write_scatter(
        dir,
        &format!("validation_N{h}"),
        &format!("GP validation, N = {h}: predicted vs true"),
        &panels,
    )
    .with_context(|| format!("the validation plots of N = {h}"))?;
    Ok(())
}

/// Median time of one period's predictions over the validation inputs.
fn time_predictions(model: &AllocatorModel, ds: &Dataset) -> Result<f64> {
    let mut predictor = model.predictor();
    let mut out = Vec::new();
    let mut times = Vec::new();
    for s in ds
        .samples
        .iter()
        .filter(|s| s.split == Split::Validation)
        .take(2000)
    {
        let t0 = Instant::now();
        predictor
            .predict(model, s.input(model.meta.feature_set).as_slice(), &mut out)
            .context("predicting")?;
        times.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    if times.is_empty() {
        return Ok(f64::NAN);
    }
    Ok(atoc_control::stats::percentile(&times, 0.5))
}
