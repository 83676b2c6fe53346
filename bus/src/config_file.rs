//! Loading a service's TOML configuration: one loader for every binary.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use thiserror::Error;

/// A configuration file that could not be used.
#[derive(Debug, Error)]
pub enum ConfigFileError {
    #[error("reading {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("parsing {path}: {reason}")]
    Parse { path: PathBuf, reason: String },
}

/// `T` from the TOML file at `path` (unknown fields are refused where `T` says so), or
/// `T::default()` without a file. Validation is the caller's, after its overrides.
pub fn load_toml<T: DeserializeOwned + Default>(path: Option<&Path>) -> Result<T, ConfigFileError> {
    path.map_or_else(|| Ok(T::default()), read_toml)
}

/// `T` from the TOML file at `path`, or from `builtin` (a shipped default file) without one.
pub fn load_toml_or<T: DeserializeOwned>(
    path: Option<&Path>,
    builtin: &str,
) -> Result<T, ConfigFileError> {
    match path {
        Some(p) => read_toml(p),
        None => parse_toml(builtin).map_err(|reason| ConfigFileError::Parse {
            path: PathBuf::from("<built-in>"),
            reason,
        }),
    }
}

fn read_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_toml(&text).map_err(|reason| ConfigFileError::Parse {
        path: path.to_path_buf(),
        reason,
    })
}

/// `T` from TOML text; the error is the parser's message (line and column included).
pub fn parse_toml<T: DeserializeOwned>(text: &str) -> Result<T, String> {
    toml::from_str(text).map_err(|e| e.to_string())
}
