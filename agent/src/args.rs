//! The `agent` command line beyond [`ServiceArgs`], and the config it resolves to.

use atoc_bus::ServiceArgs;
use clap::Args;

use crate::config::{AgentConfig, PlacementMode, PolicyKind};
use crate::error::AgentError;

/// Flags that override fields of the config file.
#[derive(Debug, Clone, Default, PartialEq, Args)]
pub struct AgentOverrides {
    /// Robot id (overrides robot).
    #[arg(long)]
    pub robot: Option<String>,
    /// lockstep | realtime (overrides clock; world-sim takes the same variable).
    #[arg(long, env = "ATOC_CLOCK")]
    pub clock: Option<atoc_protocol::ClockMode>,
    #[command(flatten)]
    pub policy: PolicyOverrides,
}

/// The fixed policy's flags, shared by `agent` and `atoc run`.
#[derive(Debug, Clone, Default, PartialEq, Args)]
pub struct PolicyOverrides {
    /// onboard | remote | remote_with_fallback (overrides policy.placement; runs the fixed
    /// policy).
    #[arg(long)]
    pub placement: Option<PlacementMode>,
    /// Horizon N (overrides policy.horizon; runs the fixed policy).
    #[arg(long)]
    pub horizon: Option<usize>,
}

impl AgentOverrides {
    pub fn apply(&self, cfg: &mut AgentConfig) {
        if let Some(r) = &self.robot {
            cfg.robot = r.clone();
        }
        if let Some(c) = self.clock {
            cfg.clock = c;
        }
        self.policy.apply(cfg);
    }
}

impl PolicyOverrides {
    /// A horizon or a placement given on the command line is the fixed policy's: it would
    /// mean nothing to the allocator, which chooses both itself.
    pub fn apply(&self, cfg: &mut AgentConfig) {
        if let Some(p) = self.placement {
            cfg.policy.placement = p;
            cfg.policy.kind = PolicyKind::Fixed;
        }
        if let Some(n) = self.horizon {
            cfg.policy.horizon = n;
            cfg.policy.kind = PolicyKind::Fixed;
        }
    }
}

impl AgentConfig {
    /// What the binary runs: `--config` (a system file's `[agent]` with `[system]`, or an
    /// agent file; the built-in system file without it), then `overrides`; checked.
    pub fn resolve(args: &ServiceArgs, overrides: &AgentOverrides) -> Result<Self, AgentError> {
        let (mut cfg, _world): (Self, _) =
            args.load_service_config("agent", atoc_bus::system::AGENT)?;
        overrides.apply(&mut cfg);
        cfg.apply_cpu_profile()?;
        cfg.validate()?;
        Ok(cfg)
    }
}
