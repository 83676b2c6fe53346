//! The shared, read-only state of one generation, its work units, and the sample a solve
//! becomes.

use atoc_control::{DdrModel, DdrState};
use atoc_nmpc::{ExitReason, NmpcSolver, SolveStatus, TargetState, WarmStart};

use crate::dataset::{Generator, Sample, Split};
use crate::error::AllocatorError;
use crate::features::Features;
use crate::generator_config::GeneratorConfig;

use super::context::GenerateContext;

/// One piece of work: an episode at one horizon, or a trajectory point at all horizons.
#[derive(Debug, Clone, Copy)]
pub(super) enum Unit {
    Random { episode: u32, horizon_idx: usize },
    Educated { point: u32 },
}

/// Which sample a solve is: the identifying fields of [`Sample`].
#[derive(Debug, Clone, Copy)]
pub(super) struct Where {
    pub(super) group: u32,
    pub(super) generator: Generator,
    pub(super) horizon: u16,
    pub(super) step: u32,
}

/// Shared, read-only state of a generation.
pub(super) struct GenerationPlan<'c, 'a> {
    pub(super) cfg: &'c GeneratorConfig,
    pub(super) ctx: &'c GenerateContext<'a>,
    pub(super) model: DdrModel,
    pub(super) sizes: Vec<u32>,
    pub(super) splits: Vec<Split>,
    pub(super) episodes: u32,
    pub(super) points: u32,
}

impl GenerationPlan<'_, '_> {
    /// Solves at `at.horizon` into `out` (2N values), `timing_repeats` times from the same
    /// start keeping the shortest time (the solutions are identical), and makes the sample.
    pub(super) fn solve_sample(
        &self,
        solver: &mut NmpcSolver,
        at: Where,
        state: &DdrState,
        target: &TargetState,
        warm: WarmStart<'_>,
        out: &mut [f64],
    ) -> Result<Sample, AllocatorError> {
        let (n, clock) = (usize::from(at.horizon), self.ctx.clock);
        let mut status = solver.solve_into(state, target, n, warm, clock, out)?;
        for _ in 1..self.cfg.timing_repeats {
            let again = solver.solve_into(state, target, n, warm, clock, out)?;
            status.solve_time_s = status.solve_time_s.min(again.solve_time_s);
        }
        Ok(self.sample(at, state, target, out, &status))
    }

    fn sample(
        &self,
        at: Where,
        state: &DdrState,
        target: &TargetState,
        inputs: &[f64],
        status: &SolveStatus,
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

    pub(super) fn run(
        &self,
        unit: Unit,
        solver: &mut NmpcSolver,
    ) -> Result<Vec<Sample>, AllocatorError> {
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
}
