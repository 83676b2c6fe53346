//! The world-sim Zenoh service: the pure [`crate::World`] driven period by period, truth and
//! encoders published, wheel commands applied at the time they really take effect.
//!
//! # One control period k (t_k = k·Ts)
//! 1. Advance the world from t_{k-1} to t_k in truth-rate steps, publishing `truth/uav` and
//!    `truth/ugv/<robot>` at every truth time strictly inside the period. Before each step the
//!    commands that arrived are checked ([`commands`]) and queued at `stamp_ns + delay_ns`;
//!    a robot holds its previous command until then.
//! 2. At t_k publish, in this order: `truth/uav`, `truth/ugv/<robot>` (every robot),
//!    `ugv/<robot>/encoders` (each reading since the previous tick, in time order), and last
//!    `clock` {stamp_ns: t_k, step: k, period_ns}.
//! 3. Lockstep: wait (wall time ≤ `lockstep_timeout_s`) until every robot's command stamped
//!    t_k is in. Realtime: do not wait; periods are paced against the wall clock
//!    (`sleep_until(start + t / realtime_factor)` on an absolute schedule, so lateness does not
//!    accumulate drift). In both, a robot whose command for period k has not arrived when
//!    tick k+1 is published gets a missed deadline.
//!
//! The run publishes ticks k = 0 … K with K = ⌈duration / Ts⌉ and returns a [`WorldReport`].
//! Lockstep runs with the same seed and the same commands are bit-identical as long as no
//! deadline is missed (a command arriving after its timeout lands at a wall-dependent time).
//!
//! Every truth sample is scored ([`crate::score`]: position and heading-alignment error per
//! robot, in the report and logged every `progress_every_s`), and each robot has a command
//! watchdog (`command_timeout_s`): a robot left without fresh commands stops its wheels.
//!
//! Before tick 0 the service declares `alive/world-sim/<world>`, subscribes to `ugv/*/cmd`,
//! and waits up to `startup_wait_s` for the agents and a compute node (module `peers`).

mod args;
pub mod commands;
pub mod config;
pub mod error;
mod peers;
mod publish;
pub mod report;
mod run;
mod shutdown;
mod watchdog;

pub use args::WorldSimOverrides;
pub use commands::{CommandGate, Rejection};
pub use config::{MAX_DURATION_S, Timing, WorldSimConfig};
pub use error::ServiceError;
pub use report::WorldReport;
pub use run::{run, run_with_scenario};
