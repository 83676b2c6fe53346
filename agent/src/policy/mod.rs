//! The allocation policy: each period, which horizon N and where to solve.
//!
//! The thesis's allocator (7.2.1) predicts, per candidate N, the first input and the compute
//! time with Gaussian processes on the features `[‖e_d‖, e_a, ω_r, ω_l, v_t, ω_t]` and picks
//! `argmin (u_i − ũ)ᵀ C_u (u_i − ũ) + c_T T_i² + J_ext`. It plugs in as a [`Policy`]
//! ([`AllocatorPolicy`], optionally audited against an oracle that solves every candidate);
//! [`FixedPolicy`] gives a configured N and placement instead.

mod audit;
mod builtin;
mod choice;
mod fixed;
mod gp;
mod report;

pub use builtin::{BUILTIN_MODEL, builtin_model_bytes, load_model, model_bytes, profile_of};
pub use choice::{Choice, Features, Outcome, Placed, Policy, PolicyContext, Ran};
pub use fixed::FixedPolicy;
pub use gp::AllocatorPolicy;
pub use report::{AllocatorReport, AuditReport, PredictionError};

use crate::config::{AgentConfig, PolicyKind};
use crate::error::ConfigError;

/// The policy the configuration names: [`FixedPolicy`], or the GP allocator reading its
/// model file.
pub fn from_config(cfg: &AgentConfig) -> Result<Box<dyn Policy>, ConfigError> {
    Ok(match cfg.policy.kind {
        PolicyKind::Fixed => Box::new(FixedPolicy::try_from(&cfg.policy)?),
        PolicyKind::Allocator => Box::new(AllocatorPolicy::from_config(cfg)?),
    })
}
