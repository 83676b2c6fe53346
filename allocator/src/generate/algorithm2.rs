//! Algorithm 2: episodes from random configurations, evolved under their own solutions.

use atoc_control::{DdrParams, DdrState, WheelInput, unicycle};
use atoc_nmpc::{NmpcConfig, NmpcSolver, TargetState, WarmStart, shift_warm_start};
use rand::Rng;

use crate::dataset::{Generator, Sample};
use crate::error::AllocatorError;
use crate::generator_config::GeneratorConfig;

use super::plan::{GenerationPlan, Where};
use super::sampling::{TAG_RANDOM, balancing_currents_a, normal, stream, uniform};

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

impl GenerationPlan<'_, '_> {
    pub(super) fn run_episode(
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
            let at = Where {
                group: episode,
                generator: Generator::Random,
                horizon,
                step: k,
            };
            out.push(self.solve_sample(solver, at, &x, &target, ws, &mut sol)?);
            if k + 1 < steps {
                x = self
                    .model
                    .step(&x, &WheelInput::new(sol[0], sol[1]), ts_s)?;
            }
        }
        Ok(out)
    }
}
