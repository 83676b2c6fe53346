//! Typed errors: configuration, bad input at the entry (counted, the agent keeps going) and
//! fatal service errors.

use atoc_control::{InvalidValue, ObserverError};
use atoc_nmpc::NmpcError;
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    #[error("agent config: {0}")]
    Toml(String),
    #[error("agent config field {field}: {reason}")]
    Invalid { field: &'static str, reason: String },
    /// A number out of its range (the field is named in it).
    #[error("agent config: {0}")]
    Value(#[from] InvalidValue),
    #[error("agent config nmpc: {0}")]
    Nmpc(NmpcError),
    #[error("agent config observer: {0}")]
    Observer(ObserverError),
}

/// One message refused at the agent's entry. The estimate it would have changed is left as
/// it was.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum InputError {
    #[error("{what} is not finite")]
    NonFinite { what: &'static str },
    #[error("{what} for robot {got:?}, this agent is {expected:?}")]
    WrongRobot {
        what: &'static str,
        expected: String,
        got: String,
    },
    #[error("{what} stamped {stamp_ns} ns is not after the last one ({last_ns} ns)")]
    OutOfOrder {
        what: &'static str,
        stamp_ns: u64,
        last_ns: u64,
    },
    #[error(
        "{what} stamped {stamp_ns} ns, beyond {limit_ns} ns (the latest tick plus the lead allowed)"
    )]
    FarFuture {
        what: &'static str,
        stamp_ns: u64,
        limit_ns: u64,
    },
    #[error(
        "clock tick step {step} period {period_ns} ns stamped {stamp_ns} ns: expected step × {expected_period_ns} ns"
    )]
    InconsistentTick {
        step: u64,
        stamp_ns: u64,
        period_ns: u64,
        expected_period_ns: u64,
    },
    #[error("more than {limit} distinct {what}: refused")]
    TooMany { what: &'static str, limit: usize },
    #[error("encoder gap of {gap_s} s: the observer restarted its angle reference")]
    EncoderGap { gap_s: f64 },
    #[error("wheel observer: {0}")]
    Observer(ObserverError),
}

impl InputError {
    /// A short stable name for counters and logs.
    pub fn reason(&self) -> &'static str {
        match self {
            InputError::NonFinite { .. } => "non_finite",
            InputError::WrongRobot { .. } => "wrong_robot",
            InputError::OutOfOrder { .. } => "out_of_order",
            InputError::FarFuture { .. } => "far_future",
            InputError::InconsistentTick { .. } => "inconsistent_tick",
            InputError::TooMany { .. } => "too_many_ids",
            InputError::EncoderGap { .. } => "encoder_gap",
            InputError::Observer(_) => "observer",
        }
    }
}

/// Why a solve reply could not be used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ReplyError {
    #[error("reply to request {got}, expected {expected}")]
    WrongRequest { expected: u64, got: u64 },
    #[error("reply carries {got} inputs, expected 2N = {expected}")]
    WrongLength { expected: usize, got: usize },
    #[error("reply carries a non-finite {what}")]
    NonFinite { what: &'static str },
}

/// Fatal errors of [`crate::run`] and of loading the configuration.
#[derive(Debug, Error)]
pub enum AgentError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("agent config file: {0}")]
    ConfigFile(#[from] atoc_bus::ConfigFileError),
    #[error("bus: {0}")]
    Bus(#[from] atoc_bus::BusError),
    #[error("nmpc setup: {0}")]
    Nmpc(NmpcError),
    #[error("observer setup: {0}")]
    Observer(ObserverError),
    #[error("model setup: {0}")]
    Model(atoc_control::ModelError),
}
