//! Why `atoc echo` or `atoc list` stopped.

#[derive(Debug, thiserror::Error)]
pub enum InspectError {
    #[error("key expression {key_expr:?}: {reason}")]
    KeyExpr { key_expr: String, reason: String },
    #[error("{flag} must be a number of seconds in (0, {max}], got {got}")]
    Seconds {
        flag: &'static str,
        got: f64,
        max: f64,
    },
    #[error("world {world:?}: {reason}")]
    World { world: String, reason: String },
    #[error("zenoh configuration: {0}")]
    Config(String),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("writing the output: {0}")]
    Output(#[from] std::io::Error),
}
