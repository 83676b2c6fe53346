//! Typed errors of the NMPC: every bad input is reported, never a panic.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum NmpcError {
    #[error("horizon {horizon} out of range 1..={max}")]
    HorizonOutOfRange { horizon: usize, max: usize },
    #[error("{what} contains a non-finite value")]
    NonFinite { what: &'static str },
    #[error("input bounds must be finite with min < max, got [{min}, {max}] rad/s")]
    BadBounds { min: f64, max: f64 },
    #[error("sample time must be positive and finite, got {ts_s} s")]
    BadTs { ts_s: f64 },
    #[error("warm start has {got} values, expected {expected} (2 per stage)")]
    WarmStartLength { expected: usize, got: usize },
    #[error("weight {name} = {value} is invalid: {why}")]
    BadWeight {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("invalid solver setting {name} = {value}: {why}")]
    BadSetting {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("buffer {what} has length {got}, expected {expected}")]
    BufferLength {
        what: &'static str,
        expected: usize,
        got: usize,
    },
}
