//! Identifiers (world, robot, camera, node ids) that are safe as one key-expression chunk.
//!
//! An id is one chunk of a Zenoh key expression, so it may not contain the chunk separator `/`,
//! the wildcard and selector characters `*`, `$`, `?`, `#`, whitespace or control characters,
//! and may not start with `@` (Zenoh's verbatim chunks, which wildcards never match). Messages
//! carry ids as [`Id`], so a decoded message's ids can be put into keys without re-checking.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::key_error::KeyError;

/// Longest id accepted, in bytes: ids are names, not payloads.
pub const MAX_ID_LEN: usize = 128;

/// A validated id: non-empty, at most [`MAX_ID_LEN`] bytes, no `/ * $ ? #`, no whitespace or
/// control characters, no leading `@`. Serialized as a plain string.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Id(String);

impl Id {
    /// Validates `s` as an id.
    pub fn new(s: impl Into<String>) -> Result<Self, KeyError> {
        let s = s.into();
        validate_id(&s)?;
        Ok(Self(s))
    }

    /// The id as a string slice.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The id as an owned string.
    pub fn into_string(self) -> String {
        self.0
    }
}

/// Checks the id rules without building an [`Id`].
pub fn validate_id(s: &str) -> Result<(), KeyError> {
    if s.is_empty() {
        return Err(KeyError::EmptyId);
    }
    if s.len() > MAX_ID_LEN {
        return Err(KeyError::IdTooLong {
            len: s.len(),
            max: MAX_ID_LEN,
        });
    }
    if s.starts_with('@') {
        return Err(KeyError::ReservedPrefix { id: s.to_owned() });
    }
    if let Some(ch) = s
        .chars()
        .find(|&c| matches!(c, '/' | '*' | '$' | '?' | '#') || c.is_whitespace() || c.is_control())
    {
        return Err(KeyError::ForbiddenChar {
            id: s.to_owned(),
            ch,
        });
    }
    Ok(())
}

impl fmt::Display for Id {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl AsRef<str> for Id {
    fn as_ref(&self) -> &str {
        &self.0
    }
}

impl FromStr for Id {
    type Err = KeyError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::new(s)
    }
}

impl TryFrom<String> for Id {
    type Error = KeyError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        Self::new(s)
    }
}

impl TryFrom<&str> for Id {
    type Error = KeyError;
    fn try_from(s: &str) -> Result<Self, Self::Error> {
        Self::new(s)
    }
}

impl From<Id> for String {
    fn from(id: Id) -> Self {
        id.0
    }
}

impl PartialEq<str> for Id {
    fn eq(&self, other: &str) -> bool {
        self.0 == other
    }
}

impl PartialEq<&str> for Id {
    fn eq(&self, other: &&str) -> bool {
        self.0 == *other
    }
}

impl Serialize for Id {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for Id {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Id::new(s).map_err(serde::de::Error::custom)
    }
}

/// A JSON string within the id rules (the recorder's schemas; `serde` writes a plain string).
#[cfg(feature = "schema")]
impl schemars::JsonSchema for Id {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Id".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "string",
            "minLength": 1,
            "maxLength": MAX_ID_LEN,
            // maxLength counts characters where MAX_ID_LEN counts bytes: a hint, not the rule.
            "pattern": "^[^@/*$?#\\s][^/*$?#\\s]*$",
            "description": "one key chunk: no / * $ ? #, whitespace or control characters, no leading @",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_ordinary_ids() {
        for s in ["r1", "ugv-0", "node_a.b", "caméra", "x@y", "a:b"] {
            assert_eq!(Id::new(s).unwrap().as_str(), s);
        }
    }

    #[test]
    fn rejects_each_forbidden_character() {
        for ch in ['/', '*', '$', '?', '#', ' ', '\t', '\n', '\u{7}'] {
            let s = format!("a{ch}b");
            assert_eq!(
                Id::new(s.clone()),
                Err(KeyError::ForbiddenChar { id: s, ch }),
                "{ch:?}"
            );
        }
        assert_eq!(Id::new(""), Err(KeyError::EmptyId));
        assert_eq!(
            Id::new("@r1"),
            Err(KeyError::ReservedPrefix { id: "@r1".into() })
        );
        let long = "a".repeat(MAX_ID_LEN + 1);
        assert!(matches!(Id::new(long), Err(KeyError::IdTooLong { .. })));
        assert!(Id::new("a".repeat(MAX_ID_LEN)).is_ok());
    }
}
