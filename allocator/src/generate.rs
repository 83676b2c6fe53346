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
//! the DDR one `T_s` with the first input ([`DdrModel::step`]). The target at step `k` is the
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

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use atoc_control::ddr::idx;
use atoc_control::{DdrModel, DdrParams, DdrState, WheelInput, unicycle};
use atoc_nmpc::{
    Clock, ExitReason, NmpcConfig, NmpcSolver, TargetState, WarmStart, shift_warm_start,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::dataset::{Dataset, DatasetMeta, Generator, Sample, Split};
use crate::error::AllocatorError;
use crate::features::Features;

/// Algorithm 2: random configurations (target at the origin, heading 0; agent random), each
/// evolved `evolution_steps` control periods under its own solution (7.1.1.2 a–d).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomConfig {
    /// iter_e: solves per episode (the first one cold, the next warm from the shifted
    /// previous solution, as the agent does).
    pub evolution_steps: u32,
    /// Agent distance from the target, uniform in the disc of this radius \[m\].
    pub max_distance_m: f64,
    /// |v_t| ≤ this fraction of what the wheels allow (assumption b) \[-\].
    pub target_speed_fraction: f64,
    /// Standard deviation of the wheel current around the friction-balancing value 7.1.8 \[A\].
    pub current_sigma_a: f64,
    /// PI integral states e_r, e_l uniform in ±this \[rad\] (assumption d).
    pub integral_max_rad: f64,
}

impl Default for RandomConfig {
    fn default() -> Self {
        Self {
            evolution_steps: 10,
            max_distance_m: 1.0,
            target_speed_fraction: 0.9,
            current_sigma_a: 0.1,
            integral_max_rad: 0.5,
        }
    }
}

/// Algorithm 3: samples around the points of a target trajectory (given by the caller, e.g. a
/// world-sim scenario's ground projection at the control period).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EducatedConfig {
    /// iter_s: samples per trajectory point.
    pub samples_per_point: u32,
    /// Table 7.1: standard deviations of the spread around the trajectory, in the state
    /// order x, y, θ, i_r, ω_r, e_r, i_l, ω_l, e_l. Algorithm 3 writes `N(0, diag(σ))`, but the
    /// table gives σ in m, rad, A, rad/s (not squared units), so these are standard deviations:
    /// the agent starts within a millimetre of the target, as in the closed loop once tracking.
    /// (Read as variances, the spread is 2.6 cm and 81 % of the first inputs saturate: no
    /// function of the 7.1.1.3 features, which carry no direction to the target, predicts them.)
    /// order x, y, θ, i_r, ω_r, e_r, i_l, ω_l, e_l.
    pub sigma: [f64; 9],
    /// Start the solve from the input that keeps pace with the target (the agent always
    /// warm-starts, so its solve times are those of a good start), or cold (thesis 8.1).
    pub warm_from_target: bool,
    /// Closed loop instead of independent draws: the point's samples are the successive
    /// states of a robot that starts at one draw and chases the trajectory from that point
    /// on, each period driven by the first input of a horizon drawn uniformly from the
    /// candidates, and solving from the previous solutions shifted. These are the states the
    /// allocator meets in the loop; independent draws around the trajectory are not.
    pub closed_loop: bool,
    /// Closed loop only: standard deviations of the noise on the target the solver sees, in
    /// the order x, y, θ, v, ω [m, m, rad, m/s, rad/s] (the camera's estimation error).
    pub target_sigma: [f64; 5],
}

impl Default for EducatedConfig {
    fn default() -> Self {
        Self {
            samples_per_point: 10,
            sigma: [7e-4, 7e-4, 10.1e-3, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1],
            warm_from_target: true,
            closed_loop: false,
            target_sigma: [0.0; 5],
        }
    }
}

/// The whole generator (the `[generator]` table of `atoc train`'s TOML).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorConfig {
    pub seed: u64,
    /// Candidate horizons (7.1.1).
    pub horizons: Vec<u16>,
    /// Samples per horizon, training plus validation (thesis: 12024 + 1336 = 13360).
    pub samples_per_horizon: u32,
    /// Fraction of groups held out for validation (thesis: 1336/13360 = 0.1).
    pub validation_fraction: f64,
    /// Fraction of samples from Algorithm 3; the rest from Algorithm 2. Default 1.0, as the
    /// thesis reports its GPs on Algorithm 3 data. Random configurations are far from the
    /// target, where the first input saturates in a direction the 7.1.1.3 features do not
    /// carry. Measured on the thesis scenario: with 20 % of them, the input RMSE rose from
    /// 0.5–1.4 to 3.3–6 rad/s, and the time saved fell from 50 % to 32 %.
    pub educated_fraction: f64,
    /// Solves per sample, keeping the shortest time (the solutions are identical): scheduler
    /// and cache noise on a shared machine only ever adds time, and a single outlier of
    /// hundreds of ms in the targets of a GP stalls its fit and biases its mean.
    pub timing_repeats: u32,
    pub random: RandomConfig,
    pub educated: EducatedConfig,
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        Self {
            seed: 2024,
            horizons: vec![10, 30, 60, 100],
            samples_per_horizon: 13360,
            validation_fraction: 0.1,
            educated_fraction: 1.0,
            timing_repeats: 2,
            random: RandomConfig::default(),
            educated: EducatedConfig::default(),
        }
    }
}

/// Largest horizon the generator accepts (the thesis uses at most 100).
pub const MAX_GENERATOR_HORIZON: u16 = 200;

fn check_finite_nonneg(field: &'static str, v: f64) -> Result<(), AllocatorError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(AllocatorError::invalid(
            field,
            format!("{v} must be finite and >= 0"),
        ))
    }
}

fn check_unit_closed(field: &'static str, v: f64) -> Result<(), AllocatorError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(AllocatorError::invalid(field, format!("{v} not in [0, 1]")))
    }
}

impl GeneratorConfig {
    /// Checks every field; [`generate`] calls it first.
    pub fn validate(&self) -> Result<(), AllocatorError> {
        if self.horizons.is_empty() {
            return Err(AllocatorError::invalid("horizons", "empty"));
        }
        for (i, &n) in self.horizons.iter().enumerate() {
            if !(1..=MAX_GENERATOR_HORIZON).contains(&n) {
                return Err(AllocatorError::invalid(
                    "horizons",
                    format!("{n} not in 1..={MAX_GENERATOR_HORIZON}"),
                ));
            }
            if self.horizons[..i].contains(&n) {
                return Err(AllocatorError::invalid(
                    "horizons",
                    format!("{n} listed twice"),
                ));
            }
        }
        if self.samples_per_horizon == 0 {
            return Err(AllocatorError::invalid(
                "samples_per_horizon",
                "must be > 0",
            ));
        }
        let f = self.validation_fraction;
        if !(f > 0.0 && f < 1.0) {
            return Err(AllocatorError::invalid(
                "validation_fraction",
                format!("{f} not in (0, 1)"),
            ));
        }
        check_unit_closed("educated_fraction", self.educated_fraction)?;
        if self.timing_repeats == 0 {
            return Err(AllocatorError::invalid("timing_repeats", "must be ≥ 1"));
        }
        let r = &self.random;
        if r.evolution_steps == 0 {
            return Err(AllocatorError::invalid(
                "random.evolution_steps",
                "must be > 0",
            ));
        }
        check_finite_nonneg("random.max_distance_m", r.max_distance_m)?;
        check_unit_closed("random.target_speed_fraction", r.target_speed_fraction)?;
        check_finite_nonneg("random.current_sigma_a", r.current_sigma_a)?;
        check_finite_nonneg("random.integral_max_rad", r.integral_max_rad)?;
        if self.educated.samples_per_point == 0 {
            return Err(AllocatorError::invalid(
                "educated.samples_per_point",
                "must be > 0",
            ));
        }
        for &v in &self.educated.sigma {
            check_finite_nonneg("educated.sigma", v)?;
        }
        for &v in &self.educated.target_sigma {
            check_finite_nonneg("educated.target_sigma", v)?;
        }
        Ok(())
    }

    /// Solves one generation performs: `samples_per_horizon × horizons` (the total of the
    /// progress callback).
    pub fn total_solves(&self) -> u64 {
        u64::from(self.samples_per_horizon) * self.horizons.len() as u64
    }

    /// Samples per horizon from Algorithm 3: `round(S · educated_fraction)`.
    pub fn educated_samples(&self) -> u32 {
        let s = self.samples_per_horizon;
        let n = (f64::from(s) * self.educated_fraction.clamp(0.0, 1.0)).round();
        (n as u32).min(s)
    }

    /// Samples per horizon from Algorithm 2 (the rest).
    pub fn random_samples(&self) -> u32 {
        self.samples_per_horizon - self.educated_samples()
    }

    /// Algorithm 2 episodes: `⌈n_rand / evolution_steps⌉`.
    pub fn random_episodes(&self) -> u32 {
        self.random_samples()
            .div_ceil(self.random.evolution_steps.max(1))
    }

    /// Algorithm 3 trajectory points: `⌈n_edu / samples_per_point⌉`.
    pub fn educated_points(&self) -> u32 {
        self.educated_samples()
            .div_ceil(self.educated.samples_per_point.max(1))
    }

    /// Validation samples per horizon the split aims at: `round(S · validation_fraction)`.
    pub fn validation_target(&self) -> u32 {
        let s = self.samples_per_horizon;
        let n = (f64::from(s) * self.validation_fraction.clamp(0.0, 1.0)).round();
        (n as u32).min(s)
    }
}

/// Everything [`generate`] needs besides the configuration.
pub struct GenerateContext<'a> {
    /// The model the solver predicts with and the episodes evolve.
    pub ddr: DdrParams,
    pub nmpc: NmpcConfig,
    /// Onboard time = measured time × this.
    pub cpu_factor: f64,
    /// Measures the solve times.
    pub clock: &'a (dyn Clock + Sync),
    /// Algorithm 3's target points; may be empty only if no educated samples are asked for.
    pub trajectory: &'a [TargetState],
    /// Worker threads, at least 1.
    pub workers: usize,
    /// Called with the number of solves just finished (a work unit's worth);
    /// the total is [`GeneratorConfig::total_solves`].
    pub progress: &'a (dyn Fn(u64) + Sync),
}

/// Domain tags of the seeded streams (8 bytes each: part of the ChaCha key).
const TAG_RANDOM: &[u8; 8] = b"random\0\0";
const TAG_EDUCATED: &[u8; 8] = b"educated";
const TAG_SPLIT: &[u8; 8] = b"split\0\0\0";

/// The ChaCha8 stream of `(seed, tag, index)`: key = seed ‖ tag ‖ index ‖ 0 (little-endian),
/// so every episode, point and the split draw from their own portable stream.
fn stream(seed: u64, tag: &[u8; 8], index: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(tag);
    key[16..24].copy_from_slice(&index.to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

/// Uniform in `[lo, hi)` (`lo` when the interval is empty): no panicking range constructor.
fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample::<f64, _>(StandardNormal)
}

/// The friction-balancing currents 7.1.8, `i = ω b/KΦ`, right and left.
pub fn balancing_currents_a(ddr: &DdrParams, omega_r_radps: f64, omega_l_radps: f64) -> [f64; 2] {
    [
        omega_r_radps * ddr.right.friction / ddr.right.motor_constant,
        omega_l_radps * ddr.left.friction / ddr.left.motor_constant,
    ]
}

/// The start of an Algorithm 2 episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomStart {
    pub state: [f64; 9],
    pub target: TargetState,
}

/// Draws episode `episode`'s start (module docs, Algorithm 2, steps 1–5).
pub fn random_start(
    cfg: &GeneratorConfig,
    nmpc: &NmpcConfig,
    ddr: &DdrParams,
    episode: u32,
) -> RandomStart {
    let rc = &cfg.random;
    let mut rng = stream(cfg.seed, TAG_RANDOM, u64::from(episode));
    let pi = std::f64::consts::PI;
    let rho = rc.max_distance_m * rng.random::<f64>().sqrt();
    let phi = uniform(&mut rng, -pi, pi);
    let theta = uniform(&mut rng, -pi, pi);
    let (lo, hi) = (nmpc.omega_min_radps, nmpc.omega_max_radps);
    let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo) * rc.target_speed_fraction);
    let wrt = uniform(&mut rng, mid - half, mid + half);
    let wlt = uniform(&mut rng, mid - half, mid + half);
    let ut = unicycle::ddr2uni(wrt, wlt, ddr.wheel_radius_m, ddr.axle_length_m);
    let wr = uniform(&mut rng, lo, hi);
    let wl = uniform(&mut rng, lo, hi);
    let [ir0, il0] = balancing_currents_a(ddr, wr, wl);
    let ir = ir0 + rc.current_sigma_a * normal(&mut rng);
    let il = il0 + rc.current_sigma_a * normal(&mut rng);
    let emax = rc.integral_max_rad;
    let er = uniform(&mut rng, -emax, emax);
    let el = uniform(&mut rng, -emax, emax);
    let (s, c) = phi.sin_cos();
    RandomStart {
        state: [rho * c, rho * s, theta, ir, wr, er, il, wl, el],
        target: TargetState {
            x_m: 0.0,
            y_m: 0.0,
            theta_rad: 0.0,
            v_mps: ut[0],
            omega_radps: ut[1],
        },
    }
}

/// The target of an episode after `t_s`: closed-form unicycle motion from `start`.
pub fn target_after(start: &TargetState, t_s: f64) -> TargetState {
    let p = unicycle::exact_motion(
        &[start.x_m, start.y_m, start.theta_rad].into(),
        start.v_mps,
        start.omega_radps,
        t_s,
    );
    TargetState {
        x_m: p[0],
        y_m: p[1],
        theta_rad: p[2],
        ..*start
    }
}

/// Algorithm 3's nominal state at a target point:
/// `[x_t, y_t, θ_t, i_rt, ω_rt, 0, i_lt, ω_lt, 0]`, `ω_·t` from uni2DDR of `(v_t, ω_t)` and
/// `i_·t` from 7.1.8.
pub fn educated_nominal(ddr: &DdrParams, target: &TargetState) -> [f64; 9] {
    let w = unicycle::uni2ddr(
        target.v_mps,
        target.omega_radps,
        ddr.wheel_radius_m,
        ddr.axle_length_m,
    );
    let [ir, il] = balancing_currents_a(ddr, w[0], w[1]);
    [
        target.x_m,
        target.y_m,
        target.theta_rad,
        ir,
        w[0],
        0.0,
        il,
        w[1],
        0.0,
    ]
}

/// Index into the trajectory of Algorithm 3's point `p` of `n_points`: spread evenly.
pub fn educated_point_index(p: u32, n_points: u32, trajectory_len: usize) -> usize {
    if n_points == 0 {
        return 0;
    }
    ((u128::from(p) * trajectory_len as u128) / u128::from(n_points)) as usize
}

/// Group sizes (samples per horizon), random episodes first, then educated points.
fn group_sizes(cfg: &GeneratorConfig) -> Vec<u32> {
    let chunks = |total: u32, per: u32| {
        let per = per.max(1);
        let n = total.div_ceil(per);
        (0..n).map(move |i| per.min(total - i * per))
    };
    chunks(cfg.random_samples(), cfg.random.evolution_steps)
        .chain(chunks(
            cfg.educated_samples(),
            cfg.educated.samples_per_point,
        ))
        .collect()
}

/// The groups of a generation, indexed by group id: (samples per horizon, split). Cheap (no
/// solve): shows what split a configuration gets.
pub fn plan_groups(cfg: &GeneratorConfig) -> Result<Vec<(u32, Split)>, AllocatorError> {
    cfg.validate()?;
    let sizes = group_sizes(cfg);
    let splits = assign_splits(cfg, &sizes);
    Ok(sizes.into_iter().zip(splits).collect())
}

/// The split of every group (module docs: seeded shuffle, first fit, one closer step).
fn assign_splits(cfg: &GeneratorConfig, sizes: &[u32]) -> Vec<Split> {
    let n = sizes.len();
    let mut order: Vec<usize> = (0..n).collect();
    let mut rng = stream(cfg.seed, TAG_SPLIT, 0);
    // Fisher–Yates with our own index draw (portable, no rand shuffle internals).
    for i in (1..n).rev() {
        let j = (rng.random::<u64>() % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    let target = i64::from(cfg.validation_target());
    let mut split = vec![Split::Train; n];
    let mut count = 0i64;
    for &g in &order {
        let s = i64::from(sizes[g]);
        if count + s <= target {
            split[g] = Split::Validation;
            count += s;
        }
    }
    if let Some(&g) = order.iter().find(|&&g| {
        split[g] == Split::Train
            && (count + i64::from(sizes[g]) - target).abs() < (count - target).abs()
    }) {
        split[g] = Split::Validation;
    }
    if n >= 2 {
        if split.iter().all(|&s| s == Split::Train) {
            split[order[0]] = Split::Validation;
        } else if split.iter().all(|&s| s == Split::Validation) {
            split[order[n - 1]] = Split::Train;
        }
    }
    split
}

/// One piece of work: an episode at one horizon, or a trajectory point at all horizons.
#[derive(Debug, Clone, Copy)]
enum Unit {
    Random { episode: u32, horizon_idx: usize },
    Educated { point: u32 },
}

/// Which sample a solve is: the identifying fields of [`Sample`].
#[derive(Debug, Clone, Copy)]
struct Where {
    group: u32,
    generator: Generator,
    horizon: u16,
    step: u32,
}

/// Shared, read-only state of a generation.
struct Plan<'c, 'a> {
    cfg: &'c GeneratorConfig,
    ctx: &'c GenerateContext<'a>,
    model: DdrModel,
    sizes: Vec<u32>,
    splits: Vec<Split>,
    episodes: u32,
    points: u32,
}

impl Plan<'_, '_> {
    fn sample(
        &self,
        at: Where,
        state: &DdrState,
        target: &TargetState,
        inputs: &[f64],
        status: &atoc_nmpc::SolveStatus,
    ) -> Sample {
        Sample {
            group: at.group,
            generator: at.generator,
            split: self.splits[at.group as usize],
            horizon: at.horizon,
            step: at.step,
            state: (*state).into(),
            target: target.to_array(),
            features: Features::new(state, target).gp_input(),
            omega_dr_radps: inputs[0],
            omega_dl_radps: inputs[1],
            solve_time_s: status.solve_time_s * self.ctx.cpu_factor,
            iterations: status.iterations,
            converged: status.exit == ExitReason::Converged,
        }
    }

    fn run(&self, unit: Unit, solver: &mut NmpcSolver) -> Result<Vec<Sample>, AllocatorError> {
        match unit {
            Unit::Random {
                episode,
                horizon_idx,
            } => self.run_episode(episode, self.cfg.horizons[horizon_idx], solver),
            Unit::Educated { point } if self.cfg.educated.closed_loop => {
                self.run_closed_loop(point, solver)
            }
            Unit::Educated { point } => self.run_point(point, solver),
        }
    }

    fn run_episode(
        &self,
        episode: u32,
        horizon: u16,
        solver: &mut NmpcSolver,
    ) -> Result<Vec<Sample>, AllocatorError> {
        let ctx = self.ctx;
        let ts_s = ctx.nmpc.ts_s;
        let start = random_start(self.cfg, &ctx.nmpc, &ctx.ddr, episode);
        let steps = self.sizes[episode as usize];
        let n = usize::from(horizon);
        let mut x = DdrState::from(start.state);
        let mut sol = vec![0.0; 2 * n];
        let mut warm = vec![0.0; 2 * n];
        let mut out = Vec::with_capacity(steps as usize);
        for k in 0..steps {
            let target = target_after(&start.target, f64::from(k) * ts_s);
            let ws = if k == 0 {
                WarmStart::Cold
            } else {
                shift_warm_start(&sol, &mut warm);
                WarmStart::Sequence(&warm)
            };
            let mut status = solver.solve_into(&x, &target, n, ws, ctx.clock, &mut sol)?;
            for _ in 1..self.cfg.timing_repeats {
                let ws = if k == 0 {
                    WarmStart::Cold
                } else {
                    WarmStart::Sequence(&warm)
                };
                let again = solver.solve_into(&x, &target, n, ws, ctx.clock, &mut sol)?;
                status.solve_time_s = status.solve_time_s.min(again.solve_time_s);
            }
            let at = Where {
                group: episode,
                generator: Generator::Random,
                horizon,
                step: k,
            };
            out.push(self.sample(at, &x, &target, &sol, &status));
            if k + 1 < steps {
                x = self
                    .model
                    .step(&x, &WheelInput::new(sol[0], sol[1]), ts_s)?;
            }
        }
        Ok(out)
    }

    fn run_point(
        &self,
        point: u32,
        solver: &mut NmpcSolver,
    ) -> Result<Vec<Sample>, AllocatorError> {
        let ctx = self.ctx;
        let cfg = self.cfg;
        let group = self.episodes + point;
        let count = self.sizes[group as usize];
        let ti = educated_point_index(point, self.points, ctx.trajectory.len());
        let target = ctx.trajectory[ti];
        let nominal = educated_nominal(&ctx.ddr, &target);
        let sd = cfg.educated.sigma;
        let warms = self.pace_inputs(&nominal);
        let mut rng = stream(cfg.seed, TAG_EDUCATED, u64::from(point));
        let mut out = Vec::with_capacity(count as usize * cfg.horizons.len());
        for j in 0..count {
            let mut xi = nominal;
            for (v, s) in xi.iter_mut().zip(sd) {
                *v += s * normal(&mut rng);
            }
            let x = DdrState::from(xi);
            for (&horizon, warm) in cfg.horizons.iter().zip(&warms) {
                let ws = if cfg.educated.warm_from_target {
                    WarmStart::Sequence(warm)
                } else {
                    WarmStart::Cold
                };
                let mut sol = solver.solve(&x, &target, usize::from(horizon), ws, ctx.clock)?;
                for _ in 1..self.cfg.timing_repeats {
                    let again = solver.solve(&x, &target, usize::from(horizon), ws, ctx.clock)?;
                    sol.status.solve_time_s =
                        sol.status.solve_time_s.min(again.status.solve_time_s);
                }
                let at = Where {
                    group,
                    generator: Generator::Educated,
                    horizon,
                    step: j,
                };
                out.push(self.sample(at, &x, &target, &sol.inputs, &sol.status));
            }
        }
        Ok(out)
    }
}

impl Plan<'_, '_> {
    /// Per candidate horizon, the constant input of `nominal`'s wheel speeds (the pace that
    /// keeps up with the target), clamped to the bounds: Algorithm 3's first warm start.
    fn pace_inputs(&self, nominal: &[f64; 9]) -> Vec<Vec<f64>> {
        let (lo, hi) = (self.ctx.nmpc.omega_min_radps, self.ctx.nmpc.omega_max_radps);
        let (wr, wl) = (
            nominal[idx::OMEGA_R].clamp(lo, hi),
            nominal[idx::OMEGA_L].clamp(lo, hi),
        );
        self.cfg
            .horizons
            .iter()
            .map(|&n| (0..usize::from(n)).flat_map(|_| [wr, wl]).collect())
            .collect()
    }

    /// Algorithm 3 in closed loop ([`EducatedConfig::closed_loop`]).
    fn run_closed_loop(
        &self,
        point: u32,
        solver: &mut NmpcSolver,
    ) -> Result<Vec<Sample>, AllocatorError> {
        let (ctx, cfg) = (self.ctx, self.cfg);
        let group = self.episodes + point;
        let count = self.sizes[group as usize];
        let ti = educated_point_index(point, self.points, ctx.trajectory.len());
        let nominal = educated_nominal(&ctx.ddr, &ctx.trajectory[ti]);
        let mut rng = stream(cfg.seed, TAG_EDUCATED, u64::from(point));
        let mut xi = nominal;
        for (v, s) in xi.iter_mut().zip(cfg.educated.sigma) {
            *v += s * normal(&mut rng);
        }
        let mut x = DdrState::from(xi);
        // Per horizon: the last solution (the next warm start once shifted).
        let mut sols = self.pace_inputs(&nominal);
        let mut warm = Vec::new();
        let mut out = Vec::with_capacity(count as usize * cfg.horizons.len());
        for j in 0..count {
            let truth = ctx.trajectory[(ti + j as usize).min(ctx.trajectory.len() - 1)];
            let mut seen = truth.to_array();
            for (v, s) in seen.iter_mut().zip(cfg.educated.target_sigma) {
                *v += s * normal(&mut rng);
            }
            let target = TargetState::from_array(seen);
            for (&horizon, sol) in cfg.horizons.iter().zip(sols.iter_mut()) {
                warm.resize(sol.len(), 0.0);
                if j == 0 {
                    warm.copy_from_slice(sol);
                } else {
                    shift_warm_start(sol, &mut warm);
                }
                let n = usize::from(horizon);
                let ws = if j == 0 && !cfg.educated.warm_from_target {
                    WarmStart::Cold
                } else {
                    WarmStart::Sequence(&warm)
                };
                let mut status = solver.solve_into(&x, &target, n, ws, ctx.clock, sol)?;
                for _ in 1..cfg.timing_repeats {
                    let again = solver.solve_into(&x, &target, n, ws, ctx.clock, sol)?;
                    status.solve_time_s = status.solve_time_s.min(again.solve_time_s);
                }
                let at = Where {
                    group,
                    generator: Generator::ClosedLoop,
                    horizon,
                    step: j,
                };
                out.push(self.sample(at, &x, &target, sol, &status));
            }
            let driver = (rng.random::<u64>() % cfg.horizons.len() as u64) as usize;
            let u = &sols[driver];
            x = self
                .model
                .step(&x, &WheelInput::new(u[0], u[1]), ctx.nmpc.ts_s)?;
        }
        Ok(out)
    }
}

fn check_context(cfg: &GeneratorConfig, ctx: &GenerateContext) -> Result<DdrModel, AllocatorError> {
    if ctx.workers == 0 {
        return Err(AllocatorError::invalid("workers", "must be >= 1"));
    }
    if !(ctx.cpu_factor.is_finite() && ctx.cpu_factor > 0.0) {
        return Err(AllocatorError::invalid(
            "cpu_factor",
            format!("{} must be positive and finite", ctx.cpu_factor),
        ));
    }
    if cfg.educated_samples() > 0 && ctx.trajectory.is_empty() {
        return Err(AllocatorError::invalid(
            "trajectory",
            "empty, but educated samples are asked for",
        ));
    }
    if let Some(i) = ctx
        .trajectory
        .iter()
        .position(|t| !t.to_array().iter().all(|v| v.is_finite()))
    {
        return Err(AllocatorError::invalid(
            "trajectory",
            format!("point {i} has a non-finite value"),
        ));
    }
    let model = DdrModel::new(ctx.ddr)?;
    // Validates the NMPC configuration against the model (the workers build their own).
    NmpcSolver::new(model.clone(), ctx.nmpc)?;
    for &n in &cfg.horizons {
        ctx.nmpc.check_horizon(usize::from(n))?;
    }
    Ok(model)
}

/// Algorithms 2 and 3 with the real solver, in parallel (module docs).
///
/// Errors: an invalid configuration or context, or a solver/model error on some sample (the
/// solver's budgets are statuses, not errors: such a sample is kept with `converged = false`).
pub fn generate(cfg: &GeneratorConfig, ctx: &GenerateContext) -> Result<Dataset, AllocatorError> {
    cfg.validate()?;
    let model = check_context(cfg, ctx)?;
    let sizes = group_sizes(cfg);
    let splits = assign_splits(cfg, &sizes);
    let plan = Plan {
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
