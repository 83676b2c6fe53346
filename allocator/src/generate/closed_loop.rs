//! Algorithm 3 in closed loop: the states a robot visits while it chases the trajectory.

use atoc_control::{DdrState, WheelInput};
use atoc_nmpc::{NmpcSolver, TargetState, WarmStart, shift_warm_start};
use rand::Rng;

use crate::dataset::{Generator, Sample};
use crate::error::AllocatorError;

use super::algorithm3::{educated_nominal, educated_point_index};
use super::plan::{GenerationPlan, Where};
use super::sampling::{TAG_EDUCATED, perturbed, stream};

impl GenerationPlan<'_, '_> {
    /// Algorithm 3 in closed loop
    /// ([`EducatedConfig::closed_loop`](crate::generator_config::EducatedConfig::closed_loop)).
    pub(super) fn run_closed_loop(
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
        let mut x = DdrState::from(perturbed(nominal, &cfg.educated.sigma, &mut rng));
        // Per horizon: the last solution (the next warm start once shifted).
        let mut sols = self.pace_inputs(&nominal);
        let mut warm = Vec::new();
        let mut out = Vec::with_capacity(count as usize * cfg.horizons.len());
        for j in 0..count {
            let truth = ctx.trajectory[(ti + j as usize).min(ctx.trajectory.len() - 1)];
            let seen = perturbed(truth.to_array(), &cfg.educated.target_sigma, &mut rng);
            let target = TargetState::from_array(seen);
            for (&horizon, sol) in cfg.horizons.iter().zip(sols.iter_mut()) {
                warm.resize(sol.len(), 0.0);
                if j == 0 {
                    warm.copy_from_slice(sol);
                } else {
                    shift_warm_start(sol, &mut warm);
                }
                let ws = if j == 0 && !cfg.educated.warm_from_target {
                    WarmStart::Cold
                } else {
                    WarmStart::Sequence(&warm)
                };
                let at = Where {
                    group,
                    generator: Generator::ClosedLoop,
                    horizon,
                    step: j,
                };
                out.push(self.solve_sample(solver, at, &x, &target, ws, sol)?);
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
