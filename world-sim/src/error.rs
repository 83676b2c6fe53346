//! Typed errors of the world core.

use atoc_control::ModelError;
use atoc_control::check::InvalidValue;
use thiserror::Error;

/// A scenario that cannot be parsed, is malformed, or asks more than the agent can do.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScenarioError {
    #[error("scenario TOML: {0}")]
    Parse(String),
    /// A number out of range; `what` is the part of the scenario, e.g. `takeoff`.
    #[error("scenario {what}: {value}")]
    Invalid { what: String, value: InvalidValue },
    /// Assumption 1 of 5.1 violated: the ground projection is faster than the agent.
    #[error(
        "{segment} exceeds the agent's actuation at t = {t_s:.2} s: {quantity} {value:.4} {unit} \
         > limit {limit:.4} {unit} ({detail})"
    )]
    Actuation {
        /// Which part of the scenario, e.g. `segment 3 (arc "fast")`.
        segment: String,
        t_s: f64,
        quantity: &'static str,
        value: f64,
        limit: f64,
        unit: &'static str,
        detail: String,
    },
    #[error("no built-in scenario named {name:?} (known: {known})")]
    UnknownBuiltin { name: String, known: String },
    /// Neither a built-in name nor a readable file.
    #[error("scenario {spec:?}: {reason}")]
    Source { spec: String, reason: String },
}

impl ScenarioError {
    /// A `map_err` adapter: the failed check, in the part `what` of the scenario.
    pub(crate) fn at(what: &str) -> impl Fn(InvalidValue) -> Self + Copy + '_ {
        move |value| Self::Invalid {
            what: what.to_string(),
            value,
        }
    }
}

/// Errors of the world: bad configuration, bad commands, bad time requests.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum WorldError {
    #[error("world config TOML: {0}")]
    ConfigParse(String),
    #[error("invalid world config: {0}")]
    InvalidConfig(String),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("no robot with index {0}")]
    UnknownRobot(usize),
    #[error("time went backwards: the world is at {now_ns} ns, asked for {requested_ns} ns")]
    TimeBackwards { now_ns: u64, requested_ns: u64 },
    #[error("wheel command is not finite: {0:?}")]
    NonFiniteCommand([f64; 2]),
    #[error("command queue of robot {robot} is full ({capacity} pending)")]
    QueueFull { robot: usize, capacity: usize },
    #[error("simulation diverged: the {what} state is not finite at t = {t_ns} ns")]
    Diverged { what: &'static str, t_ns: u64 },
}
