//! Typed errors: bad input never panics.

use thiserror::Error;

/// Everything that can go wrong when fitting, predicting or decoding a GP.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GpError {
    /// No training points, or zero input dimension.
    #[error("empty input: {0}")]
    Empty(&'static str),
    /// Slice lengths disagree with the stated dimensions.
    #[error("dimension mismatch for {what}: expected {expected}, got {got}")]
    DimensionMismatch {
        /// Which argument.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A NaN or infinite value in an input.
    #[error("non-finite value in {what} at index {index}")]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// Flat index of the first offending value.
        index: usize,
    },
    /// A configuration value outside its valid range.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// Hyperparameters that are not positive and finite.
    #[error("invalid hyperparameters: {0}")]
    InvalidHyperparams(String),
    /// The kernel matrix stayed indefinite even with the largest jitter.
    #[error("Cholesky factorization failed (n = {n}) even with jitter {jitter:e}")]
    NotPositiveDefinite {
        /// Matrix size.
        n: usize,
        /// Largest diagonal jitter tried.
        jitter: f64,
    },
    /// No restart of the hyperparameter search reached a finite likelihood.
    #[error("hyperparameter optimization failed: {0}")]
    OptimizationFailed(String),
    /// The model was built without the data needed for a predictive variance.
    #[error("this model has no predictive variance ({0})")]
    VarianceUnavailable(&'static str),
    /// Serialized model of a version this build does not read.
    #[error("unsupported model version {found} (this build reads version {supported})")]
    UnsupportedVersion {
        /// Version in the bytes.
        found: u32,
        /// Version this build reads.
        supported: u32,
    },
    /// Bytes that are not a serialized model.
    #[error("cannot decode model: {0}")]
    Decode(String),
    /// Decoded model whose contents are inconsistent.
    #[error("invalid model: {0}")]
    InvalidModel(String),
    /// A bank lookup for a key it does not hold.
    #[error("no GP for key {0}")]
    MissingKey(String),
}

/// Checks that every value is finite.
pub(crate) fn check_finite(what: &'static str, v: &[f64]) -> Result<(), GpError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(GpError::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// Checks a slice length.
pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), GpError> {
    if expected == got {
        Ok(())
    } else {
        Err(GpError::DimensionMismatch {
            what,
            expected,
            got,
        })
    }
}

/// Validates a training set: row-major `x` with `dim` columns, one target per row.
pub(crate) fn check_training(x: &[f64], dim: usize, y: &[f64]) -> Result<(), GpError> {
    if dim == 0 {
        return Err(GpError::Empty("input dimension is 0"));
    }
    if y.is_empty() {
        return Err(GpError::Empty("no training points"));
    }
    let expected = y.len().checked_mul(dim).ok_or(GpError::DimensionMismatch {
        what: "x (rows × dim)",
        expected: usize::MAX,
        got: x.len(),
    })?;
    check_len("x (rows × dim)", expected, x.len())?;
    check_finite("x", x)?;
    check_finite("y", y)?;
    Ok(())
}
