//! The allocator models shipped in the repository (`models/`, made by `atoc train` with a
//! fixed seed: `models/README.md`), one per [`CpuProfile`], built into the binary so that
//! `policy.allocator.model = "builtin"` works from any directory.

use std::borrow::Cow;

use atoc_allocator::model_file::AllocatorModel;

use crate::config::AgentConfig;
use crate::delay::CpuProfile;
use crate::error::ConfigError;

/// The model name that selects the built-in model of the agent's CPU profile.
pub const BUILTIN_MODEL: &str = "builtin";

static PI4: &[u8] = include_bytes!("../../../models/allocator-pi4.json");
static SLOW_SBC: &[u8] = include_bytes!("../../../models/allocator-slow-sbc.json");

/// The shipped model file of `profile`.
pub fn builtin_model_bytes(profile: CpuProfile) -> &'static [u8] {
    match profile {
        CpuProfile::Pi4 => PI4,
        CpuProfile::SlowSbc => SLOW_SBC,
    }
}

/// The profile whose factor the agent runs with (named, or by its `cpu_factor`).
pub fn profile_of(cfg: &AgentConfig) -> Option<CpuProfile> {
    cfg.cpu_profile.or_else(|| {
        [CpuProfile::Pi4, CpuProfile::SlowSbc]
            .into_iter()
            .find(|p| p.cpu_factor() == cfg.cpu_factor)
    })
}

/// The bytes of the model file `policy.allocator.model` names: the built-in one of the
/// agent's CPU profile for [`BUILTIN_MODEL`], else the file.
pub fn model_bytes(cfg: &AgentConfig) -> Result<Cow<'static, [u8]>, ConfigError> {
    let path = &cfg.policy.allocator.model;
    if path == BUILTIN_MODEL {
        let p = profile_of(cfg).ok_or_else(|| {
            invalid_model(format!(
                "no built-in model for cpu_factor {} (built in: pi4 = {}, slow-sbc = {}); \
                 train one with `atoc train` and name its file",
                cfg.cpu_factor,
                CpuProfile::Pi4.cpu_factor(),
                CpuProfile::SlowSbc.cpu_factor()
            ))
        })?;
        let bytes = builtin_model_bytes(p);
        // The placeholder `{}` until a trained model is committed.
        if bytes.len() < 16 {
            return Err(invalid_model(format!(
                "no built-in model for {} in this build: train one (models/README.md) or name \
                 a model file",
                p.name()
            )));
        }
        return Ok(Cow::Borrowed(bytes));
    }
    std::fs::read(path)
        .map(Cow::Owned)
        .map_err(|e| invalid_model(format!("reading {path}: {e} (make one with `atoc train`)")))
}

/// The model `policy.allocator.model` names, read and checked ([`AllocatorModel::from_bytes`]).
pub fn load_model(cfg: &AgentConfig) -> Result<AllocatorModel, ConfigError> {
    let bytes = model_bytes(cfg)?;
    AllocatorModel::from_bytes(&bytes)
        .map_err(|e| invalid_model(format!("{}: {e}", cfg.policy.allocator.model)))
}

/// The error for a model that `policy.allocator.model` names but that cannot be used.
pub(super) fn invalid_model(reason: String) -> ConfigError {
    ConfigError::Invalid {
        field: "policy.allocator.model",
        reason,
    }
}
