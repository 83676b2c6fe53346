//! atoc's external compute node (thesis chapter 4): a fixed camera that measures the agent and
//! the target, and a pool of NMPC workers. The camera core ([`camera`]) and the pool logic
//! ([`pool`]) do no I/O; [`service`] puts them on Zenoh ([`run`]), and the `compute-node`
//! binary wraps that with its [`ComputeNodeConfig`] and [`ComputeNodeOverrides`].

mod args;
pub mod camera;
pub mod config;
pub mod pool;
pub mod service;

pub use args::ComputeNodeOverrides;
pub use camera::{
    AgentEstimate, CameraConfig, CameraError, CameraEstimator, CameraOutput, CameraStats,
    UavEstimate, UavTruth, UgvTruth,
};
pub use config::{ComputeNodeConfig, ConfigError};
pub use pool::{Busy, Job, Pool, PoolConfig, PoolReport};
pub use service::{CameraFeed, CameraReport, NodeReport, ServiceError, run};
