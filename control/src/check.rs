//! Checks of configured numbers, shared by every crate's config validation so that the
//! messages read alike. Each crate wraps [`InvalidValue`] in its own error.

use thiserror::Error;

/// A number that is out of its range, named by its field.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field} must be {expected}, got {value}")]
pub struct InvalidValue {
    pub field: String,
    pub value: f64,
    pub expected: &'static str,
}

fn check(ok: bool, field: &str, value: f64, expected: &'static str) -> Result<f64, InvalidValue> {
    if ok {
        Ok(value)
    } else {
        Err(InvalidValue {
            field: field.to_string(),
            value,
            expected,
        })
    }
}

/// `v` finite and > 0.
pub fn positive(field: &str, v: f64) -> Result<f64, InvalidValue> {
    check(v.is_finite() && v > 0.0, field, v, "positive and finite")
}

/// `v` finite and ≥ 0.
pub fn non_negative(field: &str, v: f64) -> Result<f64, InvalidValue> {
    check(v.is_finite() && v >= 0.0, field, v, "finite and ≥ 0")
}

/// `v` finite.
pub fn finite(field: &str, v: f64) -> Result<f64, InvalidValue> {
    check(v.is_finite(), field, v, "finite")
}

/// Every element finite; the first offending value is reported.
pub fn all_finite(field: &str, vs: &[f64]) -> Result<(), InvalidValue> {
    match vs.iter().find(|v| !v.is_finite()) {
        Some(&v) => Err(InvalidValue {
            field: field.to_string(),
            value: v,
            expected: "finite",
        }),
        None => Ok(()),
    }
}
