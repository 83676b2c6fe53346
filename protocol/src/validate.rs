//! Semantic checks a decoded message must pass before a receiver uses it.
//!
//! Serde checks shapes; these check values: no NaN or infinity anywhere a receiver would
//! integrate or optimize it, sizes that agree (a warm start holds `2N` inputs), counts that
//! are consistent (busy workers ≤ workers).

use crate::kind::MessageKind;

/// A message that decodes but must not be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ValidationError {
    #[error("{message}.{field}{} is not finite", index.map(|i| format!("[{i}]")).unwrap_or_default())]
    NonFinite {
        message: MessageKind,
        field: &'static str,
        index: Option<usize>,
    },
    #[error("{message}.{field} out of range: {reason}")]
    OutOfRange {
        message: MessageKind,
        field: &'static str,
        reason: String,
    },
}

impl ValidationError {
    /// A short stable name for counters and logs.
    pub fn reason(&self) -> &'static str {
        match self {
            ValidationError::NonFinite { .. } => "non_finite",
            ValidationError::OutOfRange { .. } => "out_of_range",
        }
    }
}

/// Checks bound to one message kind, so errors name it.
pub(crate) struct Checker(pub(crate) MessageKind);

impl Checker {
    pub(crate) fn finite(&self, field: &'static str, v: f64) -> Result<(), ValidationError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(ValidationError::NonFinite {
                message: self.0,
                field,
                index: None,
            })
        }
    }

    /// Element `index` of a list of records.
    pub(crate) fn finite_at(
        &self,
        field: &'static str,
        index: usize,
        v: f64,
    ) -> Result<(), ValidationError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(ValidationError::NonFinite {
                message: self.0,
                field,
                index: Some(index),
            })
        }
    }

    pub(crate) fn finite_all(&self, field: &'static str, v: &[f64]) -> Result<(), ValidationError> {
        match v.iter().position(|x| !x.is_finite()) {
            None => Ok(()),
            Some(i) => Err(ValidationError::NonFinite {
                message: self.0,
                field,
                index: Some(i),
            }),
        }
    }

    /// Finite and not negative (durations, magnitudes).
    pub(crate) fn non_negative(&self, field: &'static str, v: f64) -> Result<(), ValidationError> {
        self.finite(field, v)?;
        if v < 0.0 {
            return Err(self.range(field, format!("{v} < 0")));
        }
        Ok(())
    }

    pub(crate) fn range(&self, field: &'static str, reason: String) -> ValidationError {
        ValidationError::OutOfRange {
            message: self.0,
            field,
            reason,
        }
    }
}
