//! The seeded cold-start suite of `atoc bench nmpc`: random cold instances (the robot at the
//! origin with a random heading and its wheels spinning at up to ±8 rad/s, the target up to
//! 1.5 m away in any direction), each solved by our solver from the thesis's single start
//! (every input at the upper bound) and by the multi-start ([`WarmStart::MultiStart`]), and
//! compared with a reference: the best of {zero, upper, lower} starts of an independent
//! solver. The reference is IPOPT (the CasADi peer) when it runs here, else OpEn's PANOC run
//! to a tight tolerance; a stored reference file (made by `--suite-reference-out`) is used
//! when it is for the same seed, count and problem.
//!
//! Timing: each instance is solved `repeats` times by each of our two modes; its time is
//! the median of the repeats (other processes on a shared machine stretch single solves),
//! and the rows give the p50 and p99 of those medians over the instances.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use atoc_bus::MonotonicClock;
use atoc_control::{DdrModel, DdrState, wheel};
use atoc_nmpc::{NmpcConfig, NmpcSolver, StartKind, TargetState, WarmStart};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tracing::info;

use super::report::{JobOutcome, percentile};
use super::{Job, Mode, ipopt, panoc};
use crate::instance::Problem;

/// The reference's starts, in this order in every record.
pub const REFERENCE_STARTS: [StartKind; 3] = [StartKind::Zero, StartKind::Upper, StartKind::Lower];

/// A cost counts as no worse than the reference's within this relative margin (the issue's).
pub const NO_WORSE_REL: f64 = 1e-6;

#[derive(Debug, Clone)]
pub struct SuiteOptions {
    /// Instances (0: no suite).
    pub count: usize,
    pub seed: u64,
    pub horizon: usize,
    /// Timed solves of each instance per mode.
    pub repeats: usize,
    /// Which reference to compute when no stored one matches.
    pub reference: ReferenceSolver,
    /// A stored reference to use when it matches (seed, count, horizon, problem).
    pub stored: Option<PathBuf>,
    /// Write the reference used to this file.
    pub write: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceSolver {
    Ipopt,
    Panoc,
}

/// Costs of the reference solver from each of [`REFERENCE_STARTS`], per instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    pub solver: ReferenceSolver,
    pub seed: u64,
    pub count: usize,
    pub horizon: usize,
    /// `NmpcConfig::problem_fingerprint` of the problem solved.
    pub problem: u64,
    /// How it was made (solver settings).
    pub note: String,
    /// `[zero, upper, lower]` final costs per instance.
    pub costs: Vec<[f64; 3]>,
    /// The reference solver's wall time per solve [ms], per instance and start.
    pub times_ms: Vec<[f64; 3]>,
}

impl Reference {
    pub fn best(&self, i: usize) -> f64 {
        self.costs[i].iter().copied().fold(f64::INFINITY, f64::min)
    }

    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the suite reference {}", path.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("parsing the suite reference {}", path.display()))
    }
}

/// The stored reference shipped with the repository (IPOPT, seed 1, 200 instances, N = 100).
pub fn default_reference_file() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/bench/reference/cold-suite-ipopt.json"
    ))
}

/// Instance `i` of the suite with `seed`: the draws of instance `i` come from their own
/// stream, so a shorter suite is a prefix of a longer one.
pub fn instance(model: &DdrModel, seed: u64, i: usize) -> (DdrState, TargetState) {
    use std::f64::consts::PI;
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(i as u64);
    let p = &model.params;
    let wr = wheel::steady_state(&p.right, r.random_range(-8.0..8.0));
    let wl = wheel::steady_state(&p.left, r.random_range(-8.0..8.0));
    let th: f64 = r.random_range(-PI..PI);
    let x = DdrState::from([0.0, 0.0, th, wr[0], wr[1], wr[2], wl[0], wl[1], wl[2]]);
    // Uniform over the disc of radius 1.5 m.
    let dist = 1.5 * r.random_range(0.0f64..1.0).sqrt();
    let bearing: f64 = r.random_range(-PI..PI);
    let t = TargetState::from_array([
        dist * bearing.cos(),
        dist * bearing.sin(),
        r.random_range(-PI..PI),
        r.random_range(0.0..0.3),
        r.random_range(-0.5..0.5),
    ]);
    (x, t)
}

/// One of our modes on the suite.
#[derive(Debug, Clone, Serialize)]
pub struct SuiteRow {
    pub solver: String,
    /// `single` (thesis start), `multi`, or `best3` (the reference).
    pub starts: String,
    pub horizon: usize,
    pub instances: usize,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
    pub iterations_p50: f64,
    /// Instances whose cost is no worse than the reference's best (relative 1e-6).
    pub no_worse: usize,
    pub no_worse_share: f64,
    /// Largest `(J − J_ref)/J_ref`.
    pub worse_rel_max: f64,
    /// How often each start won (multi-start).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub winners: Vec<(String, usize)>,
}

#[derive(Debug, Clone)]
pub struct SuiteReport {
    pub rows: Vec<SuiteRow>,
    pub reference: Reference,
    pub reference_source: String,
}

struct Ours {
    cost: f64,
    time_ms: f64,
    iterations: u32,
    start: StartKind,
    inputs: Vec<f64>,
}

#[allow(clippy::too_many_arguments)]
fn solve_ours(
    solver: &mut NmpcSolver,
    clock: &MonotonicClock,
    x: &DdrState,
    t: &TargetState,
    n: usize,
    warm: WarmStart<'_>,
    repeats: usize,
    u: &mut [f64],
) -> Result<Ours> {
    let mut times = Vec::with_capacity(repeats);
    let mut last = None;
    for _ in 0..repeats {
        let t0 = Instant::now();
        let st = solver.solve_into(x, t, n, warm, clock, u)?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        last = Some(st);
    }
    let st = last.context("repeats >= 1")?;
    Ok(Ours {
        cost: st.cost,
        time_ms: percentile(&times, 0.5),
        iterations: st.iterations,
        start: st.start,
        inputs: u.to_vec(),
    })
}

fn row(
    solver: &str,
    starts: &str,
    horizon: usize,
    times: &[f64],
    iters: &[f64],
    costs: &[f64],
    reference: &Reference,
) -> SuiteRow {
    let rel: Vec<f64> = costs
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let b = reference.best(i);
            (c - b) / b.abs().max(f64::MIN_POSITIVE)
        })
        .collect();
    let no_worse = rel.iter().filter(|r| **r <= NO_WORSE_REL).count();
    SuiteRow {
        solver: solver.into(),
        starts: starts.into(),
        horizon,
        instances: costs.len(),
        p50_ms: percentile(times, 0.5),
        p99_ms: percentile(times, 0.99),
        max_ms: times.iter().copied().fold(0.0, f64::max),
        iterations_p50: percentile(iters, 0.5),
        no_worse,
        no_worse_share: no_worse as f64 / costs.len().max(1) as f64,
        worse_rel_max: rel.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        winners: Vec::new(),
    }
}

/// Runs the suite.
pub fn run(
    model: &DdrModel,
    config: &NmpcConfig,
    opts: &SuiteOptions,
    panoc_opts: &panoc::PanocOptions,
    ipopt_opts: &ipopt::IpoptOptions,
) -> Result<SuiteReport> {
    if opts.count == 0 || opts.repeats == 0 {
        bail!("the suite needs at least one instance and one repeat");
    }
    let n = opts.horizon;
    let mut solver = NmpcSolver::new(model.clone(), *config).context("building our solver")?;
    let clock = MonotonicClock::new();
    let mut u = vec![0.0; 2 * n];
    let mut single = Vec::with_capacity(opts.count);
    let mut multi = Vec::with_capacity(opts.count);
    let mut jobs = Vec::new();
    let mut start = vec![0.0; 2 * n];
    info!(
        instances = opts.count,
        horizon = n,
        "cold-start suite: ours"
    );
    for i in 0..opts.count {
        let (x, t) = instance(model, opts.seed, i);
        single.push(solve_ours(
            &mut solver,
            &clock,
            &x,
            &t,
            n,
            WarmStart::Cold,
            opts.repeats,
            &mut u,
        )?);
        let m = solve_ours(
            &mut solver,
            &clock,
            &x,
            &t,
            n,
            WarmStart::MultiStart,
            opts.repeats,
            &mut u,
        )?;
        for kind in REFERENCE_STARTS {
            solver.start_sequence(kind, &x, &t, n, &mut start)?;
            jobs.push(Job {
                id: format!("suite-N{n}-i{i}-{}", kind.as_str()),
                mode: Mode::Cold,
                repeats: 1,
                problem: Problem {
                    horizon: n,
                    model: model.clone(),
                    config: *config,
                    state: x,
                    target: t,
                    warm_start: Some(start.clone()),
                },
                our_inputs: m.inputs.clone(),
                ours: JobOutcome {
                    times_ms: vec![m.time_ms],
                    iterations: m.iterations,
                    cost: m.cost,
                    converged: true,
                },
            });
        }
        multi.push(m);
    }

    let problem = config.problem_fingerprint(&model.params);
    let stored = match &opts.stored {
        Some(p) if p.is_file() => {
            let r = Reference::read(p)?;
            let fits = r.seed == opts.seed
                && r.horizon == n
                && r.problem == problem
                && r.count >= opts.count
                && r.costs.len() == r.count
                && r.times_ms.len() == r.count;
            if fits {
                Some((r, format!("stored {}", p.display())))
            } else {
                info!(file = %p.display(), "stored suite reference is for another suite: recomputing");
                None
            }
        }
        _ => None,
    };
    let (mut reference, source) = match stored {
        Some(s) => s,
        None => compute_reference(&jobs, opts, problem, panoc_opts, ipopt_opts)?,
    };
    reference.costs.truncate(opts.count);
    reference.times_ms.truncate(opts.count);
    reference.count = opts.count;
    if let Some(path) = &opts.write {
        std::fs::write(path, serde_json::to_string_pretty(&reference)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }

    let col = |v: &[Ours], f: &dyn Fn(&Ours) -> f64| -> Vec<f64> { v.iter().map(f).collect() };
    let mut rows = Vec::new();
    for (name, v) in [("single", &single), ("multi", &multi)] {
        let mut r = row(
            "ours",
            name,
            n,
            &col(v, &|o| o.time_ms),
            &col(v, &|o| f64::from(o.iterations)),
            &col(v, &|o| o.cost),
            &reference,
        );
        if name == "multi" {
            for kind in atoc_nmpc::starts::MULTI_STARTS {
                let k = v.iter().filter(|o| o.start == kind).count();
                r.winners.push((kind.as_str().to_string(), k));
            }
        }
        rows.push(r);
    }
    let ref_name = match reference.solver {
        ReferenceSolver::Ipopt => "ipopt",
        ReferenceSolver::Panoc => "panoc",
    };
    let best: Vec<f64> = (0..opts.count).map(|i| reference.best(i)).collect();
    let ref_times: Vec<f64> = reference.times_ms.iter().map(|t| t.iter().sum()).collect();
    rows.push(row(
        ref_name,
        "best3",
        n,
        &ref_times,
        &[],
        &best,
        &reference,
    ));
    Ok(SuiteReport {
        rows,
        reference,
        reference_source: source,
    })
}

fn compute_reference(
    jobs: &[Job],
    opts: &SuiteOptions,
    problem: u64,
    panoc_opts: &panoc::PanocOptions,
    ipopt_opts: &ipopt::IpoptOptions,
) -> Result<(Reference, String)> {
    let gather = |outcomes: &[JobOutcome]| -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let mut costs = Vec::with_capacity(opts.count);
        let mut times = Vec::with_capacity(opts.count);
        for c in outcomes.chunks(3) {
            costs.push([c[0].cost, c[1].cost, c[2].cost]);
            times.push([c[0].times_ms[0], c[1].times_ms[0], c[2].times_ms[0]]);
        }
        (costs, times)
    };
    let mk = |solver, note: String, (costs, times_ms)| Reference {
        solver,
        seed: opts.seed,
        count: opts.count,
        horizon: opts.horizon,
        problem,
        note,
        costs,
        times_ms,
    };
    if opts.reference == ReferenceSolver::Ipopt {
        info!(jobs = jobs.len(), "cold-start suite: IPOPT reference");
        match ipopt::run(jobs, ipopt_opts)? {
            ipopt::IpoptRun::Done(out) => {
                let note = "CasADi + IPOPT (bench/casadi_nmpc.py: exact Hessian, tol 1e-8)".into();
                return Ok((
                    mk(ReferenceSolver::Ipopt, note, gather(&out.outcomes)),
                    "IPOPT, run now".into(),
                ));
            }
            ipopt::IpoptRun::Skipped(why) => {
                tracing::warn!("IPOPT reference skipped ({why}): PANOC instead");
            }
        }
    }
    info!(jobs = jobs.len(), "cold-start suite: PANOC reference");
    let out = panoc::run(jobs, panoc_opts)?;
    let note = format!(
        "OpEn PANOC (L-BFGS {}, tolerance {:e}, cap {})",
        panoc_opts.lbfgs_memory, panoc_opts.tolerance, panoc_opts.max_iterations
    );
    Ok((
        mk(ReferenceSolver::Panoc, note, gather(&out)),
        "PANOC, run now".into(),
    ))
}

/// The suite's text table.
pub fn table(r: &SuiteReport) -> String {
    let mut s = format!(
        "cold-start suite: {} instances, N = {}, seed {}; reference: {} best of {{zero, upper, \
         lower}} ({}; {})\n",
        r.reference.count,
        r.reference.horizon,
        r.reference.seed,
        match r.reference.solver {
            ReferenceSolver::Ipopt => "IPOPT",
            ReferenceSolver::Panoc => "PANOC",
        },
        r.reference.note,
        r.reference_source
    );
    s.push_str(&format!(
        "{:<6} {:<7} {:>10} {:>10} {:>10} {:>6} {:>10} {:>8} {:>12}\n",
        "solver", "starts", "p50_ms", "p99_ms", "max_ms", "iters", "no_worse", "share", "dJ_max"
    ));
    for row in &r.rows {
        s.push_str(&format!(
            "{:<6} {:<7} {:>10.4} {:>10.4} {:>10.4} {:>6.0} {:>10} {:>7.1}% {:>12.2e}\n",
            row.solver,
            row.starts,
            row.p50_ms,
            row.p99_ms,
            row.max_ms,
            row.iterations_p50,
            format!("{}/{}", row.no_worse, row.instances),
            100.0 * row.no_worse_share,
            row.worse_rel_max
        ));
        if !row.winners.is_empty() {
            let w: Vec<String> = row
                .winners
                .iter()
                .map(|(k, c)| format!("{k} {c}"))
                .collect();
            s.push_str(&format!("       winning starts: {}\n", w.join(", ")));
        }
    }
    s.push_str(
        "times: per instance the median of the repeats, then p50/p99/max over instances; \
         no_worse: cost <= reference best x (1 + 1e-6); dJ_max: largest (J - J_ref)/J_ref\n",
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instances_are_seeded_and_in_range() {
        let m = DdrModel::thesis();
        let (a, ta) = instance(&m, 1, 5);
        let (b, tb) = instance(&m, 1, 5);
        assert_eq!(a, b);
        assert_eq!(ta.to_array(), tb.to_array());
        let (c, _) = instance(&m, 2, 5);
        assert_ne!(a, c);
        let mut far = 0.0f64;
        for i in 0..300 {
            let (x, t) = instance(&m, 9, i);
            assert!(x[4].abs() <= 8.0 && x[7].abs() <= 8.0);
            assert!(x[2].abs() <= std::f64::consts::PI);
            let d = t.x_m.hypot(t.y_m);
            assert!(d <= 1.5);
            far = far.max(d);
            // Steady wheels: the model's wheel derivatives vanish under ω_d = ω.
            let dx = m.derivative(&x, &atoc_control::WheelInput::new(x[4], x[7]));
            for k in 3..9 {
                assert!(dx[k].abs() < 1e-9, "{k}: {}", dx[k]);
            }
        }
        assert!(far > 1.4, "targets reach out to 1.5 m");
    }

    /// Every stored reference is for the bench's problem (a change of the NMPC problem that
    /// invalidates them fails here, not silently by recomputing with IPOPT) and complete;
    /// the default one is seed 1's 200 instances, the held-out ones seed 2's 120 and seeds
    /// 3 and 4's 60 each.
    #[test]
    fn the_stored_references_fit_the_benchs_problem() {
        let dir = default_reference_file().parent().unwrap().to_path_buf();
        let problem = NmpcConfig::default().problem_fingerprint(&DdrModel::thesis().params);
        let mut seeds = Vec::new();
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let r = Reference::read(&path).unwrap();
            let name = path.display();
            assert_eq!(r.problem, problem, "{name}: another NMPC problem");
            assert_eq!(
                (r.solver, r.horizon),
                (ReferenceSolver::Ipopt, 100),
                "{name}"
            );
            assert_eq!(r.costs.len(), r.count, "{name}");
            assert_eq!(r.times_ms.len(), r.count, "{name}");
            assert!(
                r.costs.iter().flatten().all(|c| c.is_finite() && *c > 0.0),
                "{name}"
            );
            seeds.push((r.seed, r.count));
        }
        seeds.sort();
        assert_eq!(seeds, [(1, 200), (2, 120), (3, 60), (4, 60)]);
    }

    #[test]
    fn rows_count_no_worse_against_the_best_reference_start() {
        let reference = Reference {
            solver: ReferenceSolver::Panoc,
            seed: 0,
            count: 3,
            horizon: 10,
            problem: 0,
            note: String::new(),
            costs: vec![[2.0, 1.0, 3.0], [5.0, 5.0, 4.0], [1.0, 1.0, 1.0]],
            times_ms: vec![[1.0; 3]; 3],
        };
        let r = row(
            "ours",
            "multi",
            10,
            &[1.0, 2.0, 3.0],
            &[1.0, 1.0, 1.0],
            &[1.0 + 1e-7, 4.5, 0.9],
            &reference,
        );
        assert_eq!(r.no_worse, 2);
        assert!((r.worse_rel_max - 0.125).abs() < 1e-12);
        assert_eq!(r.p50_ms, 2.0);
    }
}
