//! Algorithms 2 and 3 (7.1.1.2): training samples from the real NMPC solver.
//!
//! [`generate`] draws `samples_per_horizon` samples per candidate horizon: `round(S ·
//! educated_fraction)` from Algorithm 3, the rest from Algorithm 2, every one a real solve of
//! 6.3.6 by [`atoc_nmpc::NmpcSolver`].
//!
//! **Algorithm 2** (random configurations). `⌈n_rand / iter_e⌉` episodes of `iter_e` steps
//! (the last one truncated so the count is exact). Episode `i` draws its start from a ChaCha8
//! stream keyed by `(seed, "random", i)`, in this order ([`random_start`]):
//! 1. agent position uniform in the disc of radius `max_distance_m` (`r = R√u`, angle
//!    uniform), heading uniform in `[−π, π)`; the target at the origin with heading 0
//!    (assumption a);
//! 2. the target's wheel speeds `(ω_rt, ω_lt)` uniform in the bound box shrunk about its
//!    centre by `target_speed_fraction` (for the symmetric default, `|ω_·t| ≤ 0.9 ω_max`),
//!    and `(v_t, ω_t) = DDR2uni(ω_rt, ω_lt)`: by construction the target never asks more
//!    than the fraction of what the agent's wheels allow (assumption b), no rejection loop;
//! 3. agent wheel speeds `ω_r, ω_l` uniform in `[ω_min, ω_max]`;
//! 4. currents `i = ω b/KΦ + N(0, current_sigma_a²)` (7.1.8, assumption c), right then left;
//! 5. PI integrals `e_r, e_l` uniform in `±integral_max_rad` (assumption d).
//!
//! The same start serves every horizon (Algorithm 2's `j` loop sits inside the `i` loop);
//! for each horizon the episode runs separately: solve (step 0 cold, later steps warm from
//! [`atoc_nmpc::shift_warm_start`] of the previous solution, as the agent does), save, step
//! the DDR one `T_s` with the first input ([`atoc_control::DdrModel::step`]). The target at step `k` is the
//! closed-form unicycle motion ([`atoc_control::unicycle::exact_motion`]) from its start over
//! `k·T_s` at constant `(v_t, ω_t)`, so it carries no integration error.
//!
//! **Algorithm 3** (educated). `⌈n_edu / iter_s⌉` trajectory points (the last one truncated);
//! point `p` is `trajectory[⌊p · len / n_points⌋]`, i.e. spread evenly over the trajectory in
//! order (deterministic, no draw). Each sample is `ξ = ξ_nom + N(0, diag(σ²))` with
//! `ξ_nom = [x_t, y_t, θ_t, i_rt, ω_rt, 0, i_lt, ω_lt, 0]` ([`educated_nominal`]), drawn from
//! the stream `(seed, "educated", p)`; the same `ξ` is solved at every horizon, starting from
//! the constant input `(ω_rt, ω_lt)` clamped to the bounds (`warm_from_target`) or cold.
//!
//! **Algorithm 3 in closed loop** (`educated.closed_loop`). Point `p` draws one start
//! `ξ = ξ_nom + N(0, diag(σ²))` as above, then for `j = 0..iter_s`: the solver sees the
//! trajectory's point `p + j` (the last one past the end) plus `N(0, diag(target_sigma²))`,
//! every horizon is solved from its own previous solution shifted (the first step from the
//! target's input or cold), each is saved, and the robot steps one `T_s` with the first input
//! of a horizon drawn uniformly from the candidates (so the states cover whatever the
//! allocator may pick). All draws come from the point's stream `(seed, "educated", p)`.
//!
//! **Groups and split.** An episode or a trajectory point is a group (ids: episodes `0..E`,
//! then points `E..E+P`), and a whole group goes to one side. The split aims at exactly
//! `T = round(S · validation_fraction)` validation samples per horizon: groups are shuffled
//! by the stream `(seed, "split", 0)`, taken first-fit while the count stays `≤ T`, then at
//! most one more group is taken if that brings the count closer to `T`; with two or more
//! groups each side gets at least one. Every horizon has the same split. With groups of 10,
//! the count moves in steps of 10: the default (13360 per horizon, fraction 0.1, `T = 1336`)
//! gives 1340 validation and 12020 training samples per horizon (1336 is unreachable
//! without splitting a group).
//!
//! **Determinism.** Every value but `solve_time_s` depends only on the configuration, not on
//! `workers` nor on scheduling: each work unit (episode × horizon, or point) has its own
//! stream, the solver is deterministic whatever it solved before, and the output is sorted
//! by (horizon in configuration order, group, step). This needs the solve budget to be by
//! iterations: with `NmpcConfig::max_time_s` set and a real clock, where a solve stops
//! depends on the machine.

mod algorithm2;
mod algorithm3;
mod closed_loop;
mod context;
mod plan;
mod sampling;
mod split;

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use atoc_nmpc::NmpcSolver;

use crate::dataset::{Dataset, DatasetMeta, Sample};
use crate::error::AllocatorError;
pub use crate::generator_config::{
    EducatedConfig, GeneratorConfig, MAX_GENERATOR_HORIZON, RandomConfig,
};

pub use algorithm2::{RandomStart, random_start, target_after};
pub use algorithm3::{educated_nominal, educated_point_index};
pub use context::GenerateContext;
use context::check_context;
use plan::{GenerationPlan, Unit};
pub use sampling::balancing_currents_a;
pub use split::plan_groups;
use split::{assign_splits, group_sizes};

/// Algorithms 2 and 3 with the real solver, in parallel (module docs).
///
/// Errors: an invalid configuration or context, or a solver/model error on some sample (the
/// solver's budgets are statuses, not errors: such a sample is kept with `converged = false`).
pub fn generate(cfg: &GeneratorConfig, ctx: &GenerateContext) -> Result<Dataset, AllocatorError> {
    cfg.validate()?;
    let model = check_context(cfg, ctx)?;
    let sizes = group_sizes(cfg);
    let splits = assign_splits(cfg, &sizes);
    let plan = GenerationPlan {
        cfg,
        ctx,
        model,
        splits,
        episodes: cfg.random_episodes(),
        points: cfg.educated_points(),
        sizes,
    };
    let units: Vec<Unit> = (0..plan.episodes)
        .flat_map(|episode| {
            (0..cfg.horizons.len()).map(move |horizon_idx| Unit::Random {
                episode,
                horizon_idx,
            })
        })
        .chain((0..plan.points).map(|point| Unit::Educated { point }))
        .collect();
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let workers = ctx.workers.min(units.len()).max(1);
    let worker = || -> Result<Vec<Sample>, AllocatorError> {
        // One solver per worker: it keeps one workspace per horizon, allocated on the first
        // solve at that horizon and reused by the worker's later units.
        let mut solver = NmpcSolver::new(plan.model.clone(), ctx.nmpc)?;
        let mut out = Vec::new();
        while !failed.load(Ordering::Relaxed) {
            let Some(&unit) = units.get(next.fetch_add(1, Ordering::Relaxed)) else {
                break;
            };
            match plan.run(unit, &mut solver) {
                Ok(samples) => {
                    (ctx.progress)(samples.len() as u64);
                    out.extend(samples);
                }
                Err(e) => {
                    failed.store(true, Ordering::Relaxed);
                    return Err(e);
                }
            }
        }
        Ok(out)
    };
    let results: Vec<Result<Vec<Sample>, AllocatorError>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers).map(|_| s.spawn(worker)).collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    });
    let mut samples = Vec::with_capacity(cfg.total_solves() as usize);
    for r in results {
        samples.extend(r?);
    }
    let horizon_pos = |n: u16| cfg.horizons.iter().position(|&h| h == n);
    samples.sort_by_key(|s| (horizon_pos(s.horizon), s.group, s.step));
    Ok(Dataset {
        meta: DatasetMeta::new(cfg.clone(), ctx.nmpc, ctx.ddr, ctx.cpu_factor),
        samples,
    })
}
