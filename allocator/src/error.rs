//! The crate's one error type.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum AllocatorError {
    #[error("invalid {field}: {reason}")]
    Invalid { field: &'static str, reason: String },
    #[error("dataset line {line}: {reason}")]
    Csv { line: usize, reason: String },
    #[error("unsupported {what} version {found} (this build reads {supported})")]
    UnsupportedVersion {
        what: &'static str,
        found: u32,
        supported: u32,
    },
    #[error("model file: {0}")]
    Decode(String),
    #[error("dataset has no {0}")]
    Empty(String),
    #[error(transparent)]
    Nmpc(#[from] atoc_nmpc::NmpcError),
    #[error(transparent)]
    Model(#[from] atoc_control::ModelError),
    #[error(transparent)]
    Gp(#[from] atoc_gp::GpError),
    /// A GP fit failed; which horizon's.
    #[error("fitting the GPs of N={horizon}: {source}")]
    Fit {
        horizon: u16,
        source: atoc_gp::GpError,
    },
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
}

impl AllocatorError {
    pub fn invalid(field: &'static str, reason: impl Into<String>) -> Self {
        Self::Invalid {
            field,
            reason: reason.into(),
        }
    }
}
