//! A [`Scenario`]: a spec parsed, built and checked against the agent's actuation; from TOML
//! text, a built-in name or a file.

use std::path::Path;

use super::build::build_trajectory;
use super::builtin;
use super::spec::ScenarioSpec;
use crate::actuation::{self, ActuationLimits, ActuationReport};
use crate::error::ScenarioError;
use crate::trajectory::Trajectory;

/// A parsed, built and checked scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    spec: ScenarioSpec,
    trajectory: Trajectory,
    actuation: ActuationReport,
}

impl Scenario {
    /// Parse TOML and check it against the thesis agent ([`ActuationLimits::thesis`]).
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        Self::from_toml_str_with(text, &ActuationLimits::thesis())
    }

    /// Parse TOML and check it against `limits`.
    pub fn from_toml_str_with(text: &str, limits: &ActuationLimits) -> Result<Self, ScenarioError> {
        let spec: ScenarioSpec =
            toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        Self::from_spec(spec, limits)
    }

    /// Build and check a spec.
    pub fn from_spec(spec: ScenarioSpec, limits: &ActuationLimits) -> Result<Self, ScenarioError> {
        let trajectory = build_trajectory(&spec)?;
        let actuation = actuation::check(&trajectory, limits)?;
        Ok(Self {
            spec,
            trajectory,
            actuation,
        })
    }

    /// A scenario shipped in the binary, by name (see [`builtin`]).
    pub fn builtin(name: &str) -> Result<Self, ScenarioError> {
        match builtin::toml(name) {
            Some(text) => Self::from_toml_str(text),
            None => Err(ScenarioError::UnknownBuiltin {
                name: name.to_string(),
                known: builtin::names().join(", "),
            }),
        }
    }

    pub fn name(&self) -> &str {
        &self.spec.name
    }
    pub fn spec(&self) -> &ScenarioSpec {
        &self.spec
    }
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }
    /// End of the descent \[s\].
    pub fn duration_s(&self) -> f64 {
        self.trajectory.end_s()
    }
    /// Touchdown \[s\]: the end of the descent, when the landing is scored
    /// ([`crate::score`]'s module docs); the scenario's end.
    pub fn touchdown_s(&self) -> f64 {
        self.trajectory.end_s()
    }
    /// Peak ground speeds found by the check.
    pub fn actuation(&self) -> &ActuationReport {
        &self.actuation
    }
}

/// A scenario by built-in name, else by TOML file path (a relative path is from the working
/// directory; [`resolve_relative`] rebases one written in a file).
pub fn load_scenario(spec: &str) -> Result<Scenario, ScenarioError> {
    if let Some(text) = builtin::toml(spec) {
        return Scenario::from_toml_str(text);
    }
    let path = Path::new(spec);
    if !path.is_file() {
        return Err(ScenarioError::Source {
            spec: spec.to_string(),
            reason: format!(
                "neither a built-in scenario ({}) nor a file",
                builtin::names().join(", ")
            ),
        });
    }
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Source {
        spec: spec.to_string(),
        reason: e.to_string(),
    })?;
    Scenario::from_toml_str(&text)
}

/// `spec` as written in a file in `dir`: a relative path that names a file there is joined to
/// `dir`; built-in names, absolute paths and anything else are returned unchanged (so a path
/// that is not in `dir` still resolves from the working directory).
pub fn resolve_relative(spec: &str, dir: &Path) -> String {
    if builtin::toml(spec).is_some() || Path::new(spec).is_absolute() {
        return spec.to_string();
    }
    let candidate = dir.join(spec);
    if candidate.is_file() {
        candidate.display().to_string()
    } else {
        spec.to_string()
    }
}
