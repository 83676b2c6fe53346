//! Scenarios: what the quadrotor flies, as TOML.
//!
//! - [`spec`]: the TOML format (documented there) as serde types.
//! - [`build`]: a spec turned into the [`Trajectory`](crate::Trajectory): the timeline and the
//!   value checks.
//! - [`load`]: the checked [`Scenario`] (the whole reference checked against the agent's
//!   actuation, [`crate::actuation`]; a violation names the segment, the time and the
//!   offending speed), from text, a [`builtin`] name or a file.

pub mod build;
pub mod builtin;
pub mod load;
pub mod spec;

pub use build::{MAX_WAYPOINTS, MIN_LEG_S, build_trajectory};
pub use load::{Scenario, load_scenario, resolve_relative};
pub use spec::{AltitudeMove, ScenarioSpec, SegmentSpec, StartSpec, Turn, YawSpec};
