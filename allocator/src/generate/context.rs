//! What a generation runs with besides its configuration, and its checks.

use atoc_control::{DdrModel, DdrParams};
use atoc_nmpc::{Clock, NmpcConfig, NmpcSolver, TargetState};

use crate::error::AllocatorError;
use crate::generator_config::GeneratorConfig;

/// Everything `generate` needs besides the configuration.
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

pub(super) fn check_context(
    cfg: &GeneratorConfig,
    ctx: &GenerateContext,
) -> Result<DdrModel, AllocatorError> {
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
