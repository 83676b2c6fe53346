//! atoc's agent: the ground robot's controller (thesis 5.1, 6.3.1, 7.2).
//!
//! Each control period (T_s = 0.04 s, on each `clock` tick t_k) the agent
//! 1. builds ξ̃ = [x̃, ỹ, θ̃, ĩ_r, ω̃_r, ẽ_r, ĩ_l, ω̃_l, ẽ_l] and ξ̃_t = [x̃_t, ỹ_t, θ̃_t, ṽ_t, ω̃_t]
//!    (5.1.4): pose and target from the camera estimates, wheel states from the observer
//!    (A.1.15) on the encoder angles, driven by the set-points really in force
//!    ([`estimate`]);
//! 2. asks its [`Policy`] for the horizon N and the placement (onboard, remote, remote with
//!    fallback): the GP allocator of 7.2.1 ([`AllocatorPolicy`]) or a [`FixedPolicy`];
//! 3. predicts both states to the time the command will apply, `t_k + d̂` (delay
//!    compensation, [`delay`]), and solves the NMPC of 6.3.6 from there: onboard, or on the
//!    least loaded live compute node with a deadline ([`remote`]), falling back onboard;
//! 4. publishes `ugv/<robot>/cmd` (stamp t_k, delay = the compute + transport time, so the
//!    world applies it when it would really be ready) and `agent/<robot>/decision`.
//!
//! A solution ready only after the next tick is not applied: the next element of the last
//! optimal sequence is, and with nothing to hold (or before the first camera estimates) the
//! command is zero. The wheels always get one command per period. Bad input (non-finite
//! values, wrong robot, out of order, malformed or wrong-length replies) is refused with a
//! typed error at the entry, counted in the [`AgentReport`] and logged; the agent goes on.
//!
//! # Compute time
//! `timing = "measured"`: onboard = measured wall time × `cpu_factor` (default 1.0: this
//! machine stands for the robot's processor; a slower onboard CPU takes a larger factor);
//! remote = the node's reported solve time + the measured transport.
//! `timing = "modeled"`: the deterministic [`ModeledTiming`] of (N, iterations), so lockstep
//! runs are bit-reproducible.
//!
//! The pure logic is [`AgentCore`] (no zenoh, testable alone); [`run`] is the zenoh loop.

pub mod args;
pub mod config;
pub mod core;
pub mod delay;
pub mod error;
pub mod estimate;
pub mod policy;
pub mod remote;
pub mod report;
pub mod service;

pub use self::core::{AgentCore, Plan, Prepared, Sequence, StepOutput};
pub use args::{AgentOverrides, PolicyOverrides};
pub use config::{
    AgentConfig, AllocatorApply, AllocatorConfig, ModeledTiming, PlacementMode, PolicyConfig,
    PolicyKind, TimingMode,
};
pub use delay::{CpuProfile, DelayEstimator, LinkDelay, TimingModel};
pub use error::{AgentError, ConfigError, InputError, ReplyError};
pub use estimate::{CommandSchedule, Estimator};
pub use policy::{
    AllocatorPolicy, AllocatorReport, AuditReport, Choice, Features, FixedPolicy, Policy,
    PolicyContext,
};
pub use remote::{FallbackReason, NodeDirectory, RemoteAttempt};
pub use report::{AgentReport, HorizonTimes, OverheadStats};
pub use service::{run, run_with_policy};
