//! Why a key or an id was refused (shared by ids and keys).

/// Why a key or an id was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    #[error("empty id")]
    EmptyId,
    #[error("id of {len} bytes is longer than {max}")]
    IdTooLong { len: usize, max: usize },
    #[error("id {id:?} contains forbidden character {ch:?}")]
    ForbiddenChar { id: String, ch: char },
    #[error("id {id:?} starts with '@' (reserved for Zenoh verbatim chunks)")]
    ReservedPrefix { id: String },
    #[error("key {0:?} is not under `atoc/<world>/`")]
    NotAtoc(String),
    #[error("key {0:?} matches no atoc key")]
    Unrecognized(String),
    #[error("unknown liveliness role {0:?} (expected world-sim, compute-node, agent or router)")]
    UnknownRole(String),
    #[error("key is for world {got:?}, expected {expected:?}")]
    WrongWorld { expected: String, got: String },
}
