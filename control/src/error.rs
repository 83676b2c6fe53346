use thiserror::Error;

/// Errors of the models and integrators.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    #[error("step size must be positive and finite, got {0} s")]
    BadStep(f64),
    #[error("{what} is not finite")]
    NonFinite { what: &'static str },
    #[error("invalid model parameters: {0}")]
    BadParams(&'static str),
}
