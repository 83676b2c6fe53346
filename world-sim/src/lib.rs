//! Ground truth for atoc: the quadrotor (3.2.9) under its position and yaw controller (A.2.2)
//! flying a scenario, the differential-drive robots (5.1.2) with their PI wheel loops and
//! encoders. Everything but [`service`] is the pure core: no I/O, no clock, no network; the Zenoh
//! service wraps it.
//!
//! - [`trajectory`]: the C³ reference (lines, arcs with fixed v/ω and growing speed,
//!   figure-eights, rest-to-rest waypoints; septic blends at junctions).
//! - [`scenario`]: the TOML format, its build and checks, built-in and file scenarios;
//!   [`actuation`]: assumption 1 of 5.1 (the ground projection within the agent's wheels).
//! - [`quad_params`], [`quadrotor`], [`attitude`]: the model, controller and integrator.
//! - [`robot`], [`encoder`]: the DDRs, their command queues and encoders.
//! - [`config`], [`world`]: the world configuration and the [`World`] itself.
//! - [`service`]: the Zenoh service around the world (the `world-sim` binary's library).
//!
//! # Use
//! ```
//! use atoc_world_sim::{Scenario, World, WorldConfig};
//! let scenario = Scenario::builtin("thesis")?;            // or Scenario::from_toml_str(text)
//! let mut world = World::new(WorldConfig::default(), scenario)?;
//! world.apply_command_at(0, 40_000_000, [5.0, 5.0])?;     // robot 0, effective at 40 ms
//! world.advance_to(100_000_000)?;                         // to t = 100 ms (grid: 1 ms)
//! let uav = world.uav();                                  // true quadrotor state
//! let ugv = world.ugv(0).unwrap();                        // true robot state
//! let enc = world.take_encoder_readings();                // t = 0, 10, ..., 100 ms
//! assert_eq!(enc.len(), 11);
//! assert_eq!(ugv.command_radps, [5.0, 5.0]);
//! assert!(uav.position_m[2] > 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Equation numbers refer to the thesis *Nonlinear model predictive control optimization for autonomous mobile robots*.

pub mod actuation;
pub mod attitude;
pub mod config;
pub mod encoder;
pub mod error;
pub mod quad_params;
pub mod quadrotor;
pub mod robot;
pub mod scenario;
pub mod score;
pub mod service;
pub mod smooth;
pub mod trajectory;
pub mod world;

pub use actuation::{ActuationLimits, ActuationReport};
pub use config::{EncoderConfig, InitialState, ParamScale, RobotConfig, WorldConfig};
pub use encoder::EncoderReading;
pub use error::{ScenarioError, WorldError};
pub use quad_params::{PositionYawGains, QuadParams, QuadrotorConfig};
pub use quadrotor::{ControlOutput, QuadState, Quadrotor};
pub use scenario::{Scenario, ScenarioSpec};
pub use score::{ChaseMetrics, ChaseScore, LandingScore, ScoreConfig};
pub use service::{ServiceError, WorldReport, WorldSimConfig, WorldSimOverrides};
pub use trajectory::{RefSample, Trajectory};
pub use world::{UavTruth, UgvTruth, World};
