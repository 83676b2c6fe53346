//! Algorithm 3: independent draws around the points of a target trajectory.

use atoc_control::ddr::idx;
use atoc_control::{DdrParams, DdrState, unicycle};
use atoc_nmpc::{NmpcSolver, TargetState, WarmStart};

use crate::dataset::{Generator, Sample};
use crate::error::AllocatorError;

use super::plan::{GenerationPlan, Where};
use super::sampling::{TAG_EDUCATED, balancing_currents_a, perturbed, stream};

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

impl GenerationPlan<'_, '_> {
    /// Per candidate horizon, the constant input of `nominal`'s wheel speeds (the pace that
    /// keeps up with the target), clamped to the bounds: Algorithm 3's first warm start.
    pub(super) fn pace_inputs(&self, nominal: &[f64; 9]) -> Vec<Vec<f64>> {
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

    pub(super) fn run_point(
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
        let warms = self.pace_inputs(&nominal);
        let mut rng = stream(cfg.seed, TAG_EDUCATED, u64::from(point));
        let mut sol = Vec::new();
        let mut out = Vec::with_capacity(count as usize * cfg.horizons.len());
        for j in 0..count {
            let x = DdrState::from(perturbed(nominal, &cfg.educated.sigma, &mut rng));
            for (&horizon, warm) in cfg.horizons.iter().zip(&warms) {
                let ws = if cfg.educated.warm_from_target {
                    WarmStart::Sequence(warm)
                } else {
                    WarmStart::Cold
                };
                let at = Where {
                    group,
                    generator: Generator::Educated,
                    horizon,
                    step: j,
                };
                sol.resize(warm.len(), 0.0);
                out.push(self.solve_sample(solver, at, &x, &target, ws, &mut sol)?);
            }
        }
        Ok(out)
    }
}
